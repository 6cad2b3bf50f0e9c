"""Study files: strict TOML, like the scenario loader (unknown keys are errors; format in docs/studies.md).

A study is one scenario, a list of controllers, a seed, a sampling scheme and what it varies: dispersions
(a distribution per key; ``random``, ``lhs``, ``saltelli`` and ``morris`` sampling, with ``runs`` samples or base
samples) or the axes of a ``grid`` (a list of values per key; the run set is their product). A key is any
dispersible scenario key, by its dotted path, or ``controller.<option>`` (:mod:`spacerobot_mj.study.keys`).
``saltelli`` and ``morris`` studies have an ``[analysis]`` table: the global sensitivity method and the metric
columns it analyses (:mod:`spacerobot_mj.study.sensitivity`). Every problem raises :class:`StudyError`, one line
naming the file, the key and the problem. Each value is checked at load against the scenario loader itself
(or the controllers' option check): a uniform's bounds, a normal's mean, every value of a choice or a grid axis.
"""

from __future__ import annotations

import difflib
import hashlib
import math
import re
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from ..core.scenario import ScenarioError, parse_scenario, resolve_path
from . import keys as dispersible
from .sensitivity import METHODS, parse_analysis

if TYPE_CHECKING:
    from .sensitivity import Analysis

__all__ = [
    "StudyError",
    "Axis",
    "Dispersion",
    "Study",
    "load_study",
    "parse_study",
    "resolved_study",
    "SAMPLINGS",
]

STUDY_KEYS = ("name", "description", "scenario", "controllers", "runs", "seed", "sampling", "dispersions", "grid",
              "analysis", "controller_sha256")  # fmt: skip
#: where a study folder keeps a copy of each controller file its study names (``controllers/<file>.py``)
COPIES = "controllers"
REQUIRED = ("name", "scenario", "controllers")
#: sampling -> what it samples: a design of dispersions, or the grid's product
SAMPLINGS = ("random", "lhs", "grid", "saltelli", "morris")
DISTRIBUTIONS = ("uniform", "normal", "choice")
MAX_RUNS = 1_000_000  # per controller; a typo guard
_NAME = re.compile(r"^[A-Za-z0-9_.-]+$")


class StudyError(ValueError):
    """A study file is malformed; the message is one line: file, key, problem."""


def _err(src: str, key: str, problem: str) -> StudyError:
    return StudyError(f"{src}: {key}: {problem}")


@dataclass(frozen=True)
class Dispersion:
    """One dispersed scenario key.

    Attributes:
        key: dotted scenario key, e.g. ``uncertainty.payload_mass_scale``.
        kind: ``uniform`` (args = (low, high)), ``normal`` (args = (mean, std)) or ``choice`` (args = values).
        args: the distribution's parameters, in the key's unit.
    """

    key: str
    kind: str
    args: tuple


@dataclass(frozen=True)
class Axis:
    """One axis of a grid: a dispersible key and its values, in the key's unit, in file order."""

    key: str
    values: tuple


@dataclass(frozen=True)
class Study:
    """A loaded, validated study.

    Attributes:
        name, description: labels (name is also the default output folder's name).
        scenario_path: the scenario file; scenario_text: its text (what every run parses).
        controllers: controller names as the rows and the summary name them: a bundled or registered name, a
            ``module:Name``, or for a controller file ``controllers/<file>.py:Name``, the copy the study folder keeps
            (:data:`COPIES`; the file itself is found relative to the study file, as its scenario is).
        controller_files: the file of each controller file's name in ``controllers`` (the original when a study
            file is loaded, the copy when a study folder's study.toml is); :meth:`spec` says which a run loads.
        recorded_sha256: a study folder's study.toml: each copy's sha256 when the study began.
        runs: runs per controller; run ``c * runs + i`` is sample ``i`` with controller ``c``. ``random``/``lhs``:
            the file's ``runs``; ``grid``: the product of the axes' lengths; ``saltelli``: N (2D + 2) (N (D + 2)
            without second order) for N = the file's ``runs`` and D dispersions; ``morris``: N (D + 1).
        seed: the study seed; every run's seed and parameters derive from it and the sample index.
        sampling: one of :data:`SAMPLINGS`.
        dispersions: the dispersed keys in file order (every sampling but ``grid``).
        source: the study file.
        n_base: the file's ``runs`` (None for a grid): samples, or the base samples / trajectories of SALib.
        grid: the grid's axes in file order (``grid`` only).
        analysis: the sensitivity analysis (``saltelli``, ``morris``), else None.
    """

    name: str
    description: str
    scenario_path: Path
    scenario_text: str
    controllers: tuple[str, ...]
    runs: int
    seed: int
    sampling: str
    dispersions: tuple[Dispersion, ...]
    source: str = "<study>"
    n_base: int | None = None
    grid: tuple[Axis, ...] = ()
    analysis: Analysis | None = None
    controller_files: dict[str, Path] = field(default_factory=dict)
    recorded_sha256: dict[str, str] = field(default_factory=dict)

    def spec(self, controller: str, folder: Path | None = None) -> str:
        """What the run API loads for ``controller``: itself, or for a controller file the copy in the study folder
        ``folder`` (absolute, so that a worker of another folder finds it), else the file itself."""
        if controller not in self.controller_files:
            return controller
        name = controller.rpartition(":")[2]
        path = (folder / controller.rpartition(":")[0]) if folder is not None else self.controller_files[controller]
        return f"{Path(path).resolve()}:{name}"

    @property
    def n_total(self) -> int:
        return self.runs * len(self.controllers)

    @property
    def keys(self) -> tuple[str, ...]:
        return tuple(a.key for a in self.grid) if self.grid else tuple(d.key for d in self.dispersions)


def _num(src: str, key: str, v) -> float:
    if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
        raise _err(src, key, f"expected a finite number, got {v!r}")
    return float(v)


def _where(table: str, key: str) -> str:
    return f"{table}.{key!r}" if "." in key or "[" in key else f"{table}.{key}"


def _check_key(src: str, where: str, key: str, sraw: dict) -> None:
    """A dispersible key (the scenario's or controller.<option>), else one line with the nearest valid key."""
    if key == "seed":
        raise _err(src, where, dispersible.NOT_DISPERSIBLE["seed"])
    if key.startswith(dispersible.CONTROLLER_PREFIX):
        return  # checked with its values (check_values): the option's name and type per controller
    try:
        dispersible.check_key(sraw, key)
    except ValueError as exc:
        raise _err(src, where, str(exc)) from None


def _dispersion(src: str, key: str, spec) -> Dispersion:
    where = _where("dispersions", key)
    if not isinstance(spec, dict) or len(spec) != 1 or next(iter(spec)) not in DISTRIBUTIONS:
        raise _err(src, where, f"expected one distribution {{ uniform = [lo, hi] }}, {{ normal = [mean, std] }} "
                   f"or {{ choice = [v, ...] }}, got {spec!r}")  # fmt: skip
    kind, args = next(iter(spec.items()))
    if not isinstance(args, list):
        raise _err(src, f"{where}.{kind}", f"expected a list, got {args!r}")
    if kind == "choice":
        if not args or any(isinstance(a, dict | list) for a in args):
            raise _err(src, f"{where}.choice", f"expected a non-empty list of scalar values, got {args!r}")
        return Dispersion(key, kind, tuple(args))
    if len(args) != 2:
        raise _err(src, f"{where}.{kind}", f"expected 2 numbers, got {args!r}")
    a, b = (_num(src, f"{where}.{kind}[{i}]", x) for i, x in enumerate(args))
    if kind == "uniform" and not a < b:
        raise _err(src, f"{where}.uniform", f"needs low < high, got [{a}, {b}]")
    if kind == "normal" and not b > 0:
        raise _err(src, f"{where}.normal", f"needs a standard deviation > 0, got {b}")
    return Dispersion(key, kind, (a, b))


def _axis(src: str, key: str, spec) -> Axis:
    """A grid axis: a list of scalar values, or ``{ linspace = [lo, hi, n] }`` (numpy.linspace, ends included)."""
    where = _where("grid", key)
    if isinstance(spec, dict):
        args = spec.get("linspace")
        if set(spec) != {"linspace"} or not isinstance(args, list) or len(args) != 3:
            raise _err(src, where, f"expected a list of values or {{ linspace = [lo, hi, n] }}, got {spec!r}")
        lo, hi = (_num(src, f"{where}.linspace[{i}]", x) for i, x in enumerate(args[:2]))
        n = args[2]
        if isinstance(n, bool) or not isinstance(n, int) or not 1 <= n <= MAX_RUNS:
            raise _err(src, f"{where}.linspace[2]", f"expected the number of values, an integer >= 1, got {n!r}")
        if n > 1 and not lo < hi:
            raise _err(src, f"{where}.linspace", f"needs lo < hi, got [{lo}, {hi}]")
        return Axis(key, tuple(float(v) for v in np.linspace(lo, hi, n)))
    if not isinstance(spec, list) or not spec or any(isinstance(v, dict | list) for v in spec):
        raise _err(src, where, f"expected a non-empty list of scalar values or {{ linspace = [lo, hi, n] }}, "
                   f"got {spec!r}")  # fmt: skip
    if len({(type(v), v) for v in spec}) != len(spec):
        raise _err(src, where, f"values must be distinct, got {spec!r}")
    return Axis(key, tuple(spec))


def _probe_values(d: Dispersion) -> tuple:
    """Values checked against the scenario loader at load time."""
    if d.kind == "uniform":
        return d.args
    if d.kind == "normal":
        return (d.args[0],)
    return d.args


def _scenario_path(ref: str, study_dir: Path) -> Path:
    p = Path(ref)
    if p.suffix == ".toml" or "/" in ref:
        return p if p.is_absolute() else study_dir / p
    return resolve_path(ref)  # a bundled scenario name


def file_sha256(path: Path) -> str:
    """The sha256 of a file's bytes, hex."""
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def check_controller(name: str) -> None:
    """Raise ValueError (one line) if the controller cannot be found (a name, file.py:Name or package.module:Name,
    as ``--controller`` takes it)."""
    from ..controllers.loading import ControllerError, resolve
    from ..controllers.spatial_loading import SPATIAL_CONTROLLERS

    if name in SPATIAL_CONTROLLERS:  # a spatial robot's controller (the run checks it takes the scenario's robot)
        return
    try:
        resolve(name)
    except ControllerError as exc:
        raise ValueError(str(exc)) from None


def _int(src: str, key: str, v, lo: int, hi: int, what: str) -> int:
    if isinstance(v, bool) or not isinstance(v, int) or not lo <= v <= hi:
        raise _err(src, key, f"expected an integer {lo}..{hi} ({what}), got {v!r}")
    return v


def _runs(src: str, raw: dict, sampling: str, dims: int, analysis: Analysis | None) -> tuple[int | None, int]:
    """(the file's runs, runs per controller) of a sampling that is not a grid."""
    if "runs" not in raw:
        raise _err(src, "runs", "missing required key")
    if sampling not in METHODS:
        n = _int(src, "runs", raw["runs"], 1, MAX_RUNS, "the runs per controller")
        return n, n
    if dims == 0:
        raise _err(src, "dispersions", f"sampling = {sampling!r} needs at least one dispersed key")
    if sampling == "saltelli":
        n = _int(src, "runs", raw["runs"], 2, MAX_RUNS, "N, the base samples of the Saltelli design")
        if n & (n - 1):
            lo = 1 << (n.bit_length() - 1)
            raise _err(src, "runs", f"the Sobol' sequence of the Saltelli design needs N a power of 2, got {n} "
                       f"(try {lo} or {2 * lo})")  # fmt: skip
        per = n * (2 * dims + 2) if analysis is None or analysis.second_order else n * (dims + 2)
    else:
        n = _int(src, "runs", raw["runs"], 2, MAX_RUNS, "N, the Morris trajectories")
        per = n * (dims + 1)
    if per > MAX_RUNS:
        raise _err(src, "runs", f"{n} base samples make {per} runs per controller, more than {MAX_RUNS}")
    return n, per


def parse_study(raw: dict, src: str = "<study>", base_dir: Path | None = None, allow_code: bool = False) -> Study:
    """Validate a parsed study table; scenario paths are relative to ``base_dir`` (the study file's folder)."""
    base_dir = Path(".") if base_dir is None else base_dir
    if not isinstance(raw, dict):
        raise _err(src, "(top level)", "expected a table")
    for k in raw:
        if k not in STUDY_KEYS:
            near = difflib.get_close_matches(k, STUDY_KEYS, n=1)
            hint = f" (did you mean {near[0]!r}?)" if near else ""
            raise _err(src, k, f"unknown key{hint}; valid keys: {', '.join(STUDY_KEYS)}")
    for k in REQUIRED:
        if k not in raw:
            raise _err(src, k, "missing required key")
    name = raw["name"]
    if not isinstance(name, str) or not _NAME.match(name):
        raise _err(src, "name", f"expected a non-empty name of letters, digits, '_', '-', '.', got {name!r}")
    desc = raw.get("description", "")
    if not isinstance(desc, str):
        raise _err(src, "description", f"expected a string, got {desc!r}")
    ref = raw["scenario"]
    if not isinstance(ref, str) or not ref:
        raise _err(src, "scenario", f"expected a bundled scenario name or a path, got {ref!r}")
    path = _scenario_path(ref, base_dir)
    if not path.exists():
        raise _err(src, "scenario", f"{path}: file not found")
    text = path.read_text(encoding="utf-8")
    try:
        sraw = tomllib.loads(text)
        scenario = parse_scenario(sraw, str(path))
    except tomllib.TOMLDecodeError as exc:
        raise _err(src, "scenario", f"{path}: TOML syntax error: {exc}") from None
    except ScenarioError as exc:
        raise _err(src, "scenario", str(exc)) from None
    ctrls = list(raw["controllers"]) if isinstance(raw["controllers"], list) else raw["controllers"]
    if not isinstance(ctrls, list) or not ctrls or not all(isinstance(c, str) and c for c in ctrls):
        raise _err(src, "controllers", f"expected a non-empty list of controller names, got {ctrls!r}")
    if len(set(ctrls)) != len(ctrls):
        raise _err(src, "controllers", f"names must be unique, got {ctrls!r}")
    files: dict[str, Path] = {}
    for i, c in enumerate(ctrls):
        if ":" in c and not allow_code:  # a study file is data: importing a controller file runs its code
            raise _err(src, f"controllers[{i}]", f"{c!r} would import and run the code of "
                       f"{c.rpartition(':')[0]}; allow it with --allow-code (allow_code=True in the API)")  # fmt: skip
        where, _, cls = c.rpartition(":")
        if where.endswith(".py") or "/" in where or "\\" in where:  # a file, found beside the study file
            file = Path(where).expanduser()
            file = file if file.is_absolute() else base_dir / file
            label = f"{COPIES}/{file.name}:{cls}"
            if label in files and files[label].resolve() != file.resolve():
                raise _err(src, f"controllers[{i}]", f"{file} and {files[label]}: two controller files of one name")
            files[label] = file
            ctrls[i], c = label, f"{file}:{cls}"
        try:
            check_controller(c)
        except ValueError as exc:
            raise _err(src, f"controllers[{i}]", str(exc)) from None
    load = [f"{files[c]}:{c.rpartition(':')[2]}" if c in files else c for c in ctrls]  # what the checks import
    recorded = raw.get("controller_sha256", {})
    if not isinstance(recorded, dict) or not all(isinstance(v, str) for v in recorded.values()):
        raise _err(src, "controller_sha256", f"expected a table of file = sha256, got {recorded!r}")
    seed = raw.get("seed", 0)
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise _err(src, "seed", f"expected a non-negative integer, got {seed!r}")
    sampling = raw.get("sampling", "random")
    if sampling not in SAMPLINGS:
        raise _err(src, "sampling", f"must be one of {', '.join(SAMPLINGS)}; got {sampling!r}")
    grid: tuple[Axis, ...] = ()
    disp: tuple[Dispersion, ...] = ()
    if sampling == "grid":
        for k in ("runs", "dispersions"):
            if k in raw:
                raise _err(src, k, "a grid study runs the product of its [grid] axes: no runs, no dispersions")
        gtab = raw.get("grid")
        if not isinstance(gtab, dict) or not gtab:
            raise _err(src, "grid", "expected a table of axes: KEY = [values] or KEY = { linspace = [lo, hi, n] }")
        for k in gtab:
            _check_key(src, _where("grid", k), k, sraw)
        grid = tuple(_axis(src, k, v) for k, v in gtab.items())
        probes = [(_where("grid", a.key), a.key, a.values) for a in grid]
        n_base, runs = None, math.prod(len(a.values) for a in grid)
        if runs > MAX_RUNS:
            raise _err(src, "grid", f"the grid has {runs} points, more than {MAX_RUNS}")
    else:
        if "grid" in raw:
            raise _err(src, "grid", f"only a study with sampling = 'grid' has one, this one samples {sampling!r}")
        dtab = raw.get("dispersions", {})
        if not isinstance(dtab, dict):
            raise _err(src, "dispersions", "expected a table of dotted scenario keys")
        for k in dtab:
            _check_key(src, _where("dispersions", k), k, sraw)
        disp = tuple(_dispersion(src, k, v) for k, v in dtab.items())
        if sampling == "morris" and any(d.kind == "normal" for d in disp):
            bad = next(d.key for d in disp if d.kind == "normal")
            raise _err(src, _where("dispersions", bad), "Morris levels include the quantiles 0 and 1, a normal's "
                       "±infinity: give a uniform or a choice")  # fmt: skip
        probes = [(_where("dispersions", d.key), d.key, _probe_values(d)) for d in disp]
    try:
        analysis = parse_analysis(raw.get("analysis"), sampling, scenario)
    except ValueError as exc:
        raise StudyError(f"{src}: {exc}") from None
    if sampling != "grid":
        n_base, runs = _runs(src, raw, sampling, len(disp), analysis)
    for where, key, values in probes:
        try:
            dispersible.check_values(sraw, str(path), key, values, load)
        except ValueError as exc:
            raise _err(src, where, str(exc)) from None
    return Study(
        name=name,
        description=desc,
        scenario_path=path,
        scenario_text=text,
        controllers=tuple(ctrls),
        runs=runs,
        seed=seed,
        sampling=sampling,
        dispersions=disp,
        source=src,
        n_base=n_base,
        grid=grid,
        analysis=analysis,
        controller_files=files,
        recorded_sha256=dict(recorded),
    )


def load_study(path: str | Path, allow_code: bool = False) -> Study:
    """Load and validate a study file; raises :class:`StudyError` (one line) on any problem."""
    from ..resources import bundled, study_path

    path = Path(path)
    if not path.is_file() and str(path) in bundled("studies"):  # a bundled study by name
        path = study_path(str(path))
    src = str(path)
    if not path.is_file():
        names = ", ".join(bundled("studies"))
        raise StudyError(f"{src}: study file not found; a study is a .toml file or a bundled name: {names}")
    try:
        raw = tomllib.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError) as exc:
        raise StudyError(f"{src}: cannot read: {exc}") from None
    except tomllib.TOMLDecodeError as exc:
        raise StudyError(f"{src}: TOML syntax error: {exc}") from None
    return parse_study(raw, src, path.parent, allow_code)


def resolved_study(study: Study, scenario_file: str = "scenario.toml") -> dict:
    """The study with every default explicit and its scenario pointing at ``scenario_file`` (a copy of the
    scenario kept beside it): what a study directory's study.toml holds, enough to rebuild any run. A grid's
    ``linspace`` is written as its values."""
    out: dict = {
        "name": study.name,
        "description": study.description,
        "scenario": scenario_file,
        "controllers": list(study.controllers),
    }
    if study.controller_files:  # what each copy held when the study began (`study rerun` says if it changed since)
        out["controller_sha256"] = {c.rpartition(":")[0]: file_sha256(p) for c, p in study.controller_files.items()}
    if study.n_base is not None:
        out["runs"] = study.n_base
    out.update(seed=study.seed, sampling=study.sampling)
    if study.grid:
        out["grid"] = {a.key: list(a.values) for a in study.grid}
    else:
        out["dispersions"] = {d.key: {d.kind: list(d.args)} for d in study.dispersions}
    a = study.analysis
    if a is not None:
        setting = {"second_order": a.second_order} if a.method == "sobol" else {"levels": a.levels}
        out["analysis"] = {"method": a.method, "metrics": list(a.metrics), **setting}
    return out
