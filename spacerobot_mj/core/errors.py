"""The error of a malformed scenario file, shared by the scenario loader and the tables it delegates
(``[sensors]``, ``[actuators]``): one line, ``file: key: problem``."""

__all__ = ["ScenarioError"]


class ScenarioError(ValueError):
    """A scenario file is malformed; the message is one line: file, key, problem."""
