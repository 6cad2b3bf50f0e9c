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

import itertools
from dataclasses import dataclass

import numpy as np

from .spec import Dispersion, Study

__all__ = ["RunSpec", "design", "run_spec", "sample_seed", "unit_to_value"]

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
    """Quantiles, one row per sample, one column per dispersion."""
    n, dim = study.runs, len(study.dispersions)
    if dim == 0:
        return np.zeros((n, 0))
    if study.sampling == "lhs":
        from scipy.stats import qmc

        return qmc.LatinHypercube(d=dim, seed=np.random.default_rng(study.seed)).random(n)
    if study.sampling in ("saltelli", "morris"):
        from .sensitivity import unit_design

        return unit_design(study)
    return np.array([np.random.default_rng(_stream(study.seed, i)[1]).random(dim) for i in range(n)])


def design(study: Study) -> list[RunSpec]:
    """Every run of the study, in run_id order."""
    seeds = [sample_seed(study.seed, i) for i in range(study.runs)]
    if study.grid:
        keys = study.keys
        samples = [dict(zip(keys, point)) for point in itertools.product(*(a.values for a in study.grid))]
    else:
        U = _units(study)
        samples = [{d.key: unit_to_value(d, float(u)) for d, u in zip(study.dispersions, U[i])}
                   for i in range(study.runs)]  # fmt: skip
    return [
        RunSpec(run_id=c * study.runs + i, sample=i, controller=name, seed=seeds[i], overrides=samples[i])
        for c, name in enumerate(study.controllers)
        for i in range(study.runs)
    ]


def run_spec(study: Study, run_id: int) -> RunSpec:
    """One run, rebuilt from the study file and its id."""
    if not 0 <= run_id < study.n_total:
        raise IndexError(f"run_id {run_id} is outside the study's 0..{study.n_total - 1}")
    return design(study)[run_id]
