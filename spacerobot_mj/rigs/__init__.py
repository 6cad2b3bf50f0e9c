"""Rigs and reports."""
