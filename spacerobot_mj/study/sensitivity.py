"""Global sensitivity with SALib: which dispersed key matters for which metric (docs/studies.md).

A ``saltelli`` study samples the Saltelli design of SALib (``SALib.sample.sobol``, scrambled Sobol' points seeded
with the study seed): N base samples make N (2D + 2) runs per controller for D keys (N (D + 2) without the
second-order indices); ``[analysis] method = "sobol"`` then gives per metric and key the first-order index S1 (the
share of the metric's variance the key explains alone) and the total index ST (alone and with the others), each
with its 95 % bootstrap interval half-width (``SALib.analyze.sobol``; Saltelli et al. 2010, *Comput. Phys.
Commun.* 181:259). A ``morris`` study samples N Morris trajectories of D + 1 runs on a p-level grid
(``SALib.sample.morris``) and gives mu* (the mean absolute elementary effect), its interval and sigma
(``SALib.analyze.morris``; Campolongo et al. 2007). Both designs are drawn in the unit hypercube and mapped through
each dispersion's inverse CDF (:func:`~spacerobot_mj.study.design.unit_to_value`, as ``lhs`` is), so Morris
effects are per unit of each key's range: comparable between keys of different units.

The analysis runs per controller over its rows in sample order; a metric that is missing from a run (a run that
stopped early without it) or constant over the runs has no indices, and says why.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass
from pathlib import Path
from types import SimpleNamespace

import numpy as np

__all__ = ["Analysis", "METHODS", "analyze", "markdown", "metric_columns", "parse_analysis", "plot", "unit_design"]

#: the SALib designs and the analysis each is made for
METHODS = {"saltelli": "sobol", "morris": "morris"}
ANALYSIS_KEYS = ("method", "metrics", "second_order", "levels")
RESAMPLES = 100  # bootstrap resamples of the confidence intervals (SALib's default)
CONF_LEVEL = 0.95


@dataclass(frozen=True)
class Analysis:
    """The ``[analysis]`` table of a ``saltelli`` or ``morris`` study.

    Attributes:
        method: ``sobol`` (SALib.analyze.sobol on a Saltelli design) or ``morris`` (SALib.analyze.morris).
        metrics: dotted metric columns of results.parquet, e.g. ``stages.insert.errors.y_m.rms``.
        second_order: sobol: the Saltelli design of N (2D + 2) runs with second-order indices (True) or N (D + 2).
        levels: morris: the number of grid levels p of each input's unit interval.
    """

    method: str
    metrics: tuple[str, ...]
    second_order: bool = True
    levels: int = 4


def metric_columns(scenario) -> set[str] | None:
    """The columns a run of ``scenario`` gives a study's row (flattened metrics.json, ``success``,
    ``trajectory.*``), from a two-row stand-in trajectory; None if it cannot be made (then nothing is checked)."""
    from ..core.metrics import compute_metrics
    from ..core.trajectory import Trajectory
    from .table import flatten_metrics
    from .task import _trajectory_summary

    try:
        T = Trajectory(2, {"status": "ok"})
        for name in list(T):
            T.buffer(name)[:] = 0.0
        if scenario.variant == "clearance":
            T.add_channel("contact_state", ())[:] = 0.0
        T.buffer("t")[:] = (0.0, scenario.duration_s)
        T.buffer("stage")[:] = (0, len(scenario.stages) - 1)
        T.length = 2
        with warnings.catch_warnings(), np.errstate(all="ignore"):
            warnings.simplefilter("ignore")
            cols = set(flatten_metrics(compute_metrics(T, scenario)))
        return cols | {"success"} | set(_trajectory_summary(SimpleNamespace(trajectory=T)))
    except Exception:  # noqa: BLE001 - a stand-in the metrics cannot digest: check nothing rather than refuse
        return None


def parse_analysis(table, sampling: str, scenario) -> Analysis | None:
    """The ``[analysis]`` table (only with a SALib sampling, which needs it); ValueError ``key: problem``."""
    if sampling not in METHODS:
        if table is not None:
            raise ValueError(f"analysis: only a 'saltelli' or 'morris' study has one, this one samples {sampling!r}")
        return None
    if not isinstance(table, dict):
        raise ValueError(f"analysis: sampling = {sampling!r} needs an [analysis] table with metrics = [...]")
    for k in table:
        if k not in ANALYSIS_KEYS:
            raise ValueError(f"analysis.{k}: unknown key; valid keys: {', '.join(ANALYSIS_KEYS)}")
    method = table.get("method", METHODS[sampling])
    if method != METHODS[sampling]:
        raise ValueError(f"analysis.method: sampling = {sampling!r} is analysed by {METHODS[sampling]!r}, "
                         f"got {method!r}")  # fmt: skip
    metrics = table.get("metrics")
    if not isinstance(metrics, list) or not metrics or not all(isinstance(m, str) and m for m in metrics):
        raise ValueError(f"analysis.metrics: expected a non-empty list of metric columns, got {metrics!r}")
    if len(set(metrics)) != len(metrics):
        raise ValueError(f"analysis.metrics: names must be unique, got {metrics!r}")
    columns = metric_columns(scenario)
    for i, m in enumerate(metrics):
        if columns is not None and m not in columns:
            import difflib

            near = difflib.get_close_matches(m, sorted(columns), n=1, cutoff=0.5)
            hint = f" (did you mean {near[0]!r}?)" if near else ""
            raise ValueError(f"analysis.metrics[{i}]: {m!r} is not a metric column of results.parquet{hint}")
    other = "levels" if method == "sobol" else "second_order"
    if other in table:
        raise ValueError(f"analysis.{other}: not a setting of {method}")
    if method == "sobol":
        so = table.get("second_order", True)
        if not isinstance(so, bool):
            raise ValueError(f"analysis.second_order: expected true or false, got {so!r}")
        return Analysis(method, tuple(metrics), second_order=so)
    levels = table.get("levels", 4)
    if isinstance(levels, bool) or not isinstance(levels, int) or not 2 <= levels <= 1000:
        raise ValueError(f"analysis.levels: expected the Morris grid levels p, an integer 2..1000, got {levels!r}")
    return Analysis(method, tuple(metrics), levels=levels)


def _problem(keys: tuple[str, ...]) -> dict:
    return {"num_vars": len(keys), "names": list(keys), "bounds": [[0.0, 1.0]] * len(keys)}


def unit_design(study) -> np.ndarray:
    """The SALib design in the unit hypercube: one row per sample (``study.runs``), one column per dispersion."""
    problem = _problem(study.keys)
    a = study.analysis
    if study.sampling == "saltelli":
        from SALib.sample import sobol

        return sobol.sample(problem, study.n_base, calc_second_order=a.second_order, seed=study.seed)
    from SALib.sample import morris

    return morris.sample(problem, study.n_base, num_levels=a.levels, seed=study.seed)


def _f(x) -> float | None:
    x = float(x)
    return x if math.isfinite(x) else None


def analyze(study, rows: list[dict]) -> dict:
    """metric -> key -> indices (sobol: S1, S1_conf, ST, ST_conf; morris: mu_star, mu_star_conf, sigma) over one
    controller's rows; a metric without indices is ``{"error": why}``."""
    a = study.analysis
    by_sample = {r["sample"]: r for r in rows}
    if sorted(by_sample) != list(range(study.runs)):
        return {m: {"error": f"{len(by_sample)} of {study.runs} runs stored: the design is incomplete"}
                for m in a.metrics}  # fmt: skip
    problem = _problem(study.keys)
    out: dict = {}
    for m in a.metrics:
        raw = [by_sample[i].get(m) for i in range(study.runs)]
        bad = [i for i, v in enumerate(raw) if not isinstance(v, int | float) or not math.isfinite(v)]
        if bad:
            statuses = sorted({str(by_sample[i].get("status")) for i in bad})
            out[m] = {"error": f"{len(bad)} of {study.runs} runs have no value (status {', '.join(statuses)})"}
            continue
        Y = np.array(raw, dtype=float)
        if np.ptp(Y) == 0.0:
            out[m] = {"error": f"constant ({Y[0]:.6g}) over the runs: no variance to apportion"}
            continue
        with warnings.catch_warnings(), np.errstate(all="ignore"):
            warnings.simplefilter("ignore")
            if a.method == "sobol":
                from SALib.analyze import sobol

                Si = sobol.analyze(problem, Y, calc_second_order=a.second_order, num_resamples=RESAMPLES,
                                   conf_level=CONF_LEVEL, seed=study.seed)  # fmt: skip
                names: tuple[str, ...] = ("S1", "S1_conf", "ST", "ST_conf")
            else:
                from SALib.analyze import morris

                Si = morris.analyze(problem, unit_design(study), Y, num_resamples=RESAMPLES, conf_level=CONF_LEVEL,
                                    num_levels=a.levels, seed=study.seed)  # fmt: skip
                names = ("mu_star", "mu_star_conf", "sigma")
        out[m] = {k: {n: _f(Si[n][j]) for n in names} for j, k in enumerate(study.keys)}
    return out


def _rank(indices: dict, method: str) -> list[str]:
    """Keys by total index ST (sobol) or mu* (morris), largest first."""
    by = "ST" if method == "sobol" else "mu_star"
    return sorted(indices, key=lambda k: -(indices[k][by] if indices[k][by] is not None else -math.inf))


def _g(v) -> str:
    return "–" if v is None else f"{v:.3g}"


def markdown(sens: dict, study) -> list[str]:
    """summary.md's lines of one controller's indices: a table per metric, keys by their total effect."""
    a = study.analysis
    if a.method == "sobol":
        head = ["| key | S1 | ± (95 %) | ST | ± (95 %) |", "|---|---|---|---|---|"]
        cols: tuple[str, ...] = ("S1", "S1_conf", "ST", "ST_conf")
        what = f"Sobol indices (Saltelli design, N = {study.n_base}, {study.runs} runs; ± the 95 % bootstrap " \
               "half-width)"  # fmt: skip
    else:
        head = ["| key | mu* | ± (95 %) | sigma |", "|---|---|---|---|"]
        cols = ("mu_star", "mu_star_conf", "sigma")
        what = f"Morris screening ({study.n_base} trajectories, {a.levels} levels, {study.runs} runs; effects " \
               "per unit of each key's range)"  # fmt: skip
    L = ["", f"{what}:"]
    for m, indices in sens.items():
        L += ["", f"`{m}`:", ""]
        if "error" in indices:
            L.append(f"no indices: {indices['error']}.")
            continue
        L += head
        L += [f"| `{k}` | " + " | ".join(_g(indices[k][c]) for c in cols) + " |" for k in _rank(indices, a.method)]
    return L


def plot(per_controller: dict[str, dict], study, out: Path) -> list[Path]:
    """One bar chart per metric, ``sensitivity_<metric>.png``: S1 and ST (or mu* and sigma) per key with their
    intervals, a group of bars per controller."""
    import matplotlib.pyplot as plt

    a = study.analysis
    bars = (("S1", "S1_conf"), ("ST", "ST_conf")) if a.method == "sobol" else (("mu_star", "mu_star_conf"),
                                                                              ("sigma", None))  # fmt: skip
    written = []
    keys = study.keys
    x = np.arange(len(keys))
    for m in a.metrics:
        if all("error" in per_controller[c][m] for c in per_controller):
            continue
        fig, ax = plt.subplots(figsize=(max(5.0, 1.3 * len(keys) + 2.0), 3.6))
        fig.subplots_adjust(left=0.1, right=0.98, bottom=0.3, top=0.88)
        n = len(per_controller) * len(bars)
        w = 0.8 / n
        j = 0
        for c, sens in per_controller.items():
            ind = sens[m]
            for name, conf in bars:
                if "error" not in ind:
                    h = [ind[k][name] if ind[k][name] is not None else np.nan for k in keys]
                    err = [ind[k][conf] or 0.0 for k in keys] if conf else None
                    label = f"{c.rpartition('/')[2]}: {name}"  # a file controller by its file name
                    ax.bar(x - 0.4 + (j + 0.5) * w, h, w, yerr=err, capsize=2, label=label)
                j += 1
        ax.set_xticks(x, keys, rotation=20, ha="right", fontsize=7)
        ax.axhline(0.0, color="k", lw=0.6)
        ax.set_title(m, fontsize=9)
        ax.set_ylabel("index" if a.method == "sobol" else "effect per unit range")
        ax.legend(fontsize=7)
        path = out / f"sensitivity_{m}.png"
        fig.savefig(path, dpi=90)
        plt.close(fig)
        written.append(path)
    return written
