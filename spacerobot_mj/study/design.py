"""The study design: which run is which, its seed and its dispersed parameters.

Run ``run_id = c * runs + i`` is sample ``i`` with controller ``c``: the controllers see the same samples
(a paired comparison). Sample ``i``'s stream is ``SeedSequence(study_seed).spawn(runs)[i]`` (numpy's
``SeedSequence(study_seed, spawn_key=(i,))``), split in two: one child gives the run's seed (what the run
API takes, e.g. for the sensor noise), the other the random draws. ``lhs`` draws one Latin hypercube of
``runs`` points up front from the study seed (scipy.stats.qmc) instead. Either way a run depends on the
study file and its index only, never on the number of workers or the order runs finish.

``grid`` runs the product of the axes (``itertools.product`` in the file's axis order: the last axis varies
fastest); ``saltelli`` and ``morris`` draw SALib's design in the unit hypercube from the study seed
(:func:`spacerobot_mj.study.sensitivity.unit_design`) and map it like ``lhs``. Every sampling gives sample ``i``
the run seed above.
"""

from __future__ import annotations

from collections.abc import Container, Iterator
from dataclasses import dataclass

import numpy as np

from .spec import Dispersion, Study

__all__ = ["RunSpec", "design", "iter_design", "run_spec", "sample_seed", "unit_to_value"]

_U_EPS = 1e-12  # a normal's quantile is clipped to [eps, 1 - eps]: u = 0 would map to -inf


@dataclass(frozen=True)
class RunSpec:
    """One run of a study: what the task gets."""

    run_id: int
    sample: int
    controller: str
    seed: int
    overrides: dict


def _stream(study_seed: int, i: int) -> tuple[np.random.SeedSequence, np.random.SeedSequence]:
    seed_child, draw_child = np.random.SeedSequence(study_seed, spawn_key=(i,)).spawn(2)
    return seed_child, draw_child


def sample_seed(study_seed: int, i: int) -> int:
    """The run seed of sample ``i`` (a 31-bit non-negative integer, valid as a scenario seed)."""
    return int(_stream(study_seed, i)[0].generate_state(1, np.uint32)[0] >> 1)


def unit_to_value(d: Dispersion, u: float):
    """The value of a dispersion at the quantile u in [0, 1) (inverse CDF)."""
    if d.kind == "uniform":
        lo, hi = d.args
        return float(lo + u * (hi - lo))
    if d.kind == "normal":
        from scipy.stats import norm  # scipy.stats takes a second to import: only when needed

        mean, std = d.args
        return float(norm.ppf(min(max(u, _U_EPS), 1.0 - _U_EPS), loc=mean, scale=std))
    values = d.args
    return values[min(int(u * len(values)), len(values) - 1)]


def _units(study: Study) -> np.ndarray:
    """The quantiles drawn up front (lhs, saltelli, morris), one row per sample, one column per dispersion."""
    if study.sampling == "lhs":
        from scipy.stats import qmc

        return qmc.LatinHypercube(d=len(study.dispersions), seed=np.random.default_rng(study.seed)).random(study.runs)
    from .sensitivity import unit_design

    return unit_design(study)


def _grid_point(study: Study, i: int) -> dict:
    """Sample ``i`` of a grid: ``itertools.product``'s ``i``-th point (the last axis varies fastest)."""
    point = []
    for axis in reversed(study.grid):
        i, k = divmod(i, len(axis.values))
        point.append(axis.values[k])
    return dict(zip(study.keys, reversed(point)))


def _sample(study: Study, i: int, U: np.ndarray | None) -> dict:
    """Sample ``i``'s dispersed parameters; ``U``: the study's quantile matrix where it has one (lhs, saltelli,
    morris), else None (a grid, or random sampling: row ``i``'s own stream)."""
    if study.grid:
        return _grid_point(study, i)
    if U is None:
        u = np.random.default_rng(_stream(study.seed, i)[1]).random(len(study.dispersions))
    else:
        u = U[i]
    return {d.key: unit_to_value(d, float(x)) for d, x in zip(study.dispersions, u)}


def _matrix(study: Study) -> np.ndarray | None:
    """The quantile matrix drawn up front, or None where each sample has its own stream (or is a grid point)."""
    if study.grid or study.sampling == "random" or not study.dispersions:
        return None
    return _units(study)


def iter_design(study: Study, skip: Container[int] = ()) -> Iterator[RunSpec]:
    """Every run of the study, built as it is taken (a study of a million runs is not held in memory), sample by
    sample: sample ``i``'s run for each controller, then sample ``i + 1``'s (a study stopped early has compared
    the controllers on the same samples). Run ids in ``skip`` (a resumed study's finished rows) are left out.
    The same runs as :func:`design`."""
    U = _matrix(study)
    for i in range(study.runs):
        ids = [c * study.runs + i for c in range(len(study.controllers))]
        if all(r in skip for r in ids):
            continue
        seed, overrides = sample_seed(study.seed, i), _sample(study, i, U)
        for c, name in enumerate(study.controllers):
            if ids[c] not in skip:
                yield RunSpec(run_id=ids[c], sample=i, controller=name, seed=seed, overrides=overrides)


def design(study: Study) -> list[RunSpec]:
    """Every run of the study, in run_id order."""
    return sorted(iter_design(study), key=lambda r: r.run_id)


def run_spec(study: Study, run_id: int) -> RunSpec:
    """One run, rebuilt from the study file and its id (without building the others)."""
    if not 0 <= run_id < study.n_total:
        raise IndexError(f"run_id {run_id} is outside the study's 0..{study.n_total - 1}")
    c, i = divmod(run_id, study.runs)
    overrides = _sample(study, i, _matrix(study))
    return RunSpec(run_id=run_id, sample=i, controller=study.controllers[c], seed=sample_seed(study.seed, i),
                   overrides=overrides)  # fmt: skip
