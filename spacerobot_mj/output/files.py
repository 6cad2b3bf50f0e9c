"""Files written whole or not at all: a temporary file in the same folder, renamed into place; an OSError is an
:class:`~spacerobot_mj.core.errors.OutputError` naming the file."""

from __future__ import annotations

import json
import os
import tempfile
from pathlib import Path

from ..core.errors import OutputError
from ..core.trajectory import to_jsonable

__all__ = ["write_atomic", "write_json_atomic"]


def write_atomic(path: Path, write) -> Path:
    """``write(tmp)`` to a temporary file in ``path``'s folder, then rename it to ``path``: ``path`` never holds a half
    written file. An OSError is an :class:`~spacerobot_mj.core.errors.OutputError` naming ``path`` (the temporary
    file is removed)."""
    path = Path(path)
    try:
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
        os.close(fd)
    except OSError as exc:
        raise OutputError.of(exc, path) from None
    try:
        write(Path(tmp))
        os.chmod(tmp, 0o644)
        os.replace(tmp, path)
    except OSError as exc:
        Path(tmp).unlink(missing_ok=True)
        raise OutputError(path, OutputError.of(exc).reason, exc.errno) from None
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path


def write_json_atomic(path: Path, data: dict) -> None:
    """Write JSON atomically (:func:`write_atomic`)."""

    def dump(tmp: Path) -> None:
        with open(tmp, "w", encoding="utf-8") as f:
            json.dump(to_jsonable(data), f, indent=2, sort_keys=False, allow_nan=False)
            f.write("\n")

    write_atomic(path, dump)
