"""The results table: metrics.json flattened into dotted columns, and rows into Parquet.

A column is named by its dotted path in metrics.json (``errors.theta0_rad.max``; list items by index,
stages by name: ``stages.insert.errors.y_m.max``), so pandas, polars or DuckDB read results.parquet
without a schema document. Columns of a study's own: ``run_id``, ``sample``, ``controller``, ``seed``, one
per dispersed key (its dotted scenario key), ``status``, ``message``, ``success``, ``trajectory.*``,
``wall_time_s`` and ``worker`` (the only two that differ between executions of the same study).
"""

from __future__ import annotations

import math
from pathlib import Path

import pyarrow as pa
import pyarrow.parquet as pq

__all__ = ["ENV_PREFIX", "SKIP_METRICS", "VOLATILE", "env_columns", "flatten_metrics", "to_table", "write_parquet"]

#: metrics.json keys not copied as metric columns: strings or lists of records the row holds elsewhere
#: (status, message), text, and wall time (a column of its own)
SKIP_METRICS = ("scenario", "controller", "seed", "status", "message", "success", "success_criterion", "events",
                "contact_sequence", "provenance", "wall_time_s", "spec.against")  # fmt: skip
#: the columns that may differ between two executions of the same study
VOLATILE = ("wall_time_s", "worker")
#: the columns of what a row ran on (``env.mujoco_version``, ...: :func:`env_columns`); `study rerun` names them
#: when its numbers differ
ENV_PREFIX = "env."


def env_columns(metrics: dict) -> dict:
    """A row's environment: the versions, platform and git revision of its metrics' provenance, and the sha256 of a
    file or module controller's source."""
    prov = metrics.get("provenance", {})
    keys = ("package_version", "mujoco_version", "numpy_version", "python_version", "platform", "git_sha")
    out = {f"{ENV_PREFIX}{k}": prov.get(k) for k in keys}
    out[f"{ENV_PREFIX}controller_sha256"] = prov.get("controller", {}).get("source_sha256")
    return out


LEAD = ("run_id", "sample", "controller", "seed")


def _flat(prefix: str, v, out: dict) -> None:
    if prefix in SKIP_METRICS:
        return
    if isinstance(v, dict):
        for k, x in v.items():
            _flat(f"{prefix}.{k}" if prefix else str(k), x, out)
    elif isinstance(v, list | tuple):
        for i, x in enumerate(v):
            key = x["name"] if isinstance(x, dict) and isinstance(x.get("name"), str) else str(i)
            _flat(f"{prefix}.{key}", x, out)
    elif isinstance(v, bool | int | float) or v is None:
        out[prefix] = v
    # strings (labels such as a stage's name or impedance) are not metric columns


def flatten_metrics(metrics: dict) -> dict:
    """Every scalar of a metrics.json dict under its dotted path (see module docstring)."""
    out: dict = {}
    _flat("", metrics, out)
    return {k: (None if isinstance(v, float) and not math.isfinite(v) else v) for k, v in out.items()}


def _column_type(values: list) -> pa.DataType:
    present = [v for v in values if v is not None]
    if not present:
        return pa.float64()
    if all(isinstance(v, bool) for v in present):
        return pa.bool_()
    if all(isinstance(v, int) and not isinstance(v, bool) for v in present):
        return pa.int64()
    if all(isinstance(v, int | float) and not isinstance(v, bool) for v in present):
        return pa.float64()
    return pa.string()


def _cast(v, t: pa.DataType):
    if v is None:
        return None
    if t == pa.float64():
        return float(v)
    if t == pa.string():
        return str(v)
    return v


def column_order(rows: list[dict], dispersed: tuple[str, ...]) -> list[str]:
    """Bookkeeping first, then the dispersed keys, the outcome, the metric columns in first-seen order."""
    head = [*LEAD, *dispersed, "status", "message", "success"]
    seen = dict.fromkeys(head)
    for r in rows:
        for k in r:
            seen.setdefault(k)
    tail = [k for k in seen if k not in head and k not in VOLATILE]
    return head + tail + list(VOLATILE)


def to_table(rows: list[dict], dispersed: tuple[str, ...]) -> pa.Table:
    """Rows (dicts, any subset of columns each) as one typed Arrow table sorted by run_id."""
    rows = sorted(rows, key=lambda r: r["run_id"])
    cols = column_order(rows, dispersed)
    arrays = {}
    for c in cols:
        vals = [r.get(c) for r in rows]
        t = _column_type(vals)
        arrays[c] = pa.array([_cast(v, t) for v in vals], type=t)
    return pa.table(arrays)


def write_parquet(rows: list[dict], dispersed: tuple[str, ...], path: Path) -> Path:
    """results.parquet, written to a temporary name and renamed into place."""
    tmp = path.with_name(f".{path.name}.tmp")
    pq.write_table(to_table(rows, dispersed), tmp)
    tmp.replace(path)
    return path
