"""A minimal TOML writer for the tables this package writes (resolved study files, dispersed scenarios).

Python's ``tomllib`` only reads. Values written here read back with ``tomllib`` to the same Python objects:
floats through ``repr`` (shortest round-trip form), strings as JSON-escaped basic strings.
"""

from __future__ import annotations

import json
import math
import re

__all__ = ["dumps", "value"]

_BARE = re.compile(r"^[A-Za-z0-9_-]+$")


def _key(k: str) -> str:
    return k if _BARE.match(k) else json.dumps(k)


def value(v) -> str:
    """One TOML value (inline form)."""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if not math.isfinite(v):
            raise ValueError(f"TOML has no portable form for {v!r} here")
        return repr(v)
    if isinstance(v, str):
        return json.dumps(v, ensure_ascii=False)
    if isinstance(v, list | tuple):
        return "[" + ", ".join(value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{ " + ", ".join(f"{_key(k)} = {value(x)}" for k, x in v.items()) + " }"
    raise TypeError(f"cannot write {type(v).__name__} {v!r} as TOML")


def _is_table_array(v) -> bool:
    return isinstance(v, list) and bool(v) and all(isinstance(x, dict) for x in v)


def dumps(raw: dict) -> str:
    """A document: scalars first, then one ``[table]`` per dict, one ``[[array]]`` per list of dicts.

    Nested dicts inside a table are written inline (``{ a = 1 }``), which is what the scenario and study
    formats use.
    """
    head, tables = [], []
    for k, v in raw.items():
        if isinstance(v, dict):
            body = "\n".join(f"{_key(a)} = {value(b)}" for a, b in v.items())
            tables.append(f"[{_key(k)}]\n{body}".rstrip())
        elif _is_table_array(v):
            for item in v:
                body = "\n".join(f"{_key(a)} = {value(b)}" for a, b in item.items())
                tables.append(f"[[{_key(k)}]]\n{body}".rstrip())
        else:
            head.append(f"{_key(k)} = {value(v)}")
    return "\n".join(head) + "\n\n" + "\n\n".join(tables) + "\n"
