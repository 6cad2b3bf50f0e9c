"""The errors a command reports in one line: a malformed scenario file (shared by the scenario loader and the
tables it delegates, ``[sensors]``, ``[actuators]``: ``file: key: problem``) and an output that could not be
written (``cannot write FILE: the OS error``)."""

from __future__ import annotations

__all__ = ["OutputError", "ScenarioError"]


class ScenarioError(ValueError):
    """A scenario file is malformed; the message is one line: file, key, problem."""


class OutputError(Exception):
    """A file of a run's output could not be written (disk full, permission, a vanished folder). What was written
    completely stays; ``path`` is the file, ``reason`` the OS error in one line."""

    def __init__(self, path: object, reason: object, errno: int | None = None):
        self.path, self.reason, self.errno = str(path), " ".join(str(reason).split()), errno
        super().__init__(f"cannot write {self.path}: {self.reason}")

    @classmethod
    def of(cls, exc: BaseException, path: object = None) -> OutputError:
        """An OSError (or an OutputError) as an OutputError naming its file (the error's own, else ``path``)."""
        if isinstance(exc, OutputError):
            return exc
        name = getattr(exc, "filename", None) or path or "an output file"
        reason = f"[Errno {exc.errno}] {exc.strerror}" if isinstance(exc, OSError) and exc.strerror else str(exc)
        return cls(name, reason, exc.errno if isinstance(exc, OSError) else None)
