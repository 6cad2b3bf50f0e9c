"""The core of a run."""
