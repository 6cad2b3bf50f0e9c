"""spacerobot-mj: run the paper's scenarios on MuJoCo ground truth.

The CLI only wires stages together (scenario -> run -> metrics, plots, logs) and holds no physics. Its exit codes
are :data:`EXIT_CODES`.
"""

from __future__ import annotations

import argparse
import atexit
import os
import sys
import threading
import tomllib
from pathlib import Path
from typing import NoReturn

import numpy as np

from .controllers.base import IMPEDANCE_MODES

#: the controllers `compare` runs on a planar scenario when --controllers is not given
COMPARE_DEFAULT = "nominal_rbf,rbf,pd,ppc,computed_torque"
EXIT_FAILED = 1
EXIT_BAD_INPUT = 2
EXIT_DIVERGED = 3
EXIT_OUTPUT = 4
EXIT_INTERRUPTED = 130
#: every exit code of every command, and what it means (the README's table is checked against it)
EXIT_CODES = {
    0: "success",
    EXIT_FAILED: "the run finished but missed its success criterion (`criteria_failed` in metrics.json says which)",
    EXIT_BAD_INPUT: "bad input: one line on stderr, no traceback, no folder left behind",
    EXIT_DIVERGED: "the run stopped early (diverged, over the force limit, controller error)",
    EXIT_OUTPUT: "an output could not be written (disk full, permission, a vanished folder): one line naming the "
    "file and the OS error; every file written completely stays",
    EXIT_INTERRUPTED: "interrupted (Ctrl-C, SIGTERM): the run's files are closed, partial results kept "
    "(`complete: false`)",
}


def _summary(metrics: dict) -> str:
    """The run's table per stage, in compare's vocabulary (compare.HEADERS), and a legend line."""
    from .rigs.compare import HEADERS, LEGEND

    keys = ("theta0_rad", "x_m", "y_m", "theta_t_rad", "y_c_m", "force_n", "force_virtual_n")
    heads = [HEADERS[k][1] for k in keys]
    widths = [max(len(h), 9) for h in heads]
    rows = [f"{'stage':<10} " + " ".join(f"{h:>{w}}" for h, w in zip(heads, widths, strict=True))]
    for s in metrics["stages"]:
        cells = []
        for k, w in zip(keys, widths, strict=True):
            v = s["errors"][k][HEADERS[k][0]]
            text = "-" if v is None else f"{v:.3f}" if k.startswith("force") else f"{v:.2e}"
            cells.append(f"{text:>{w}}")
        rows.append(f"{s['name']:<10} " + " ".join(cells))
    rows.append(LEGEND)
    rows.append(_verdicts(metrics))
    return "\n".join(rows)


def _verdicts(metrics: dict) -> str:
    """The run's two verdicts, each saying what it covers: the spec over the rows it judged, then whether the run
    stopped early, then success with the criteria it missed."""
    sp = metrics["spec"]
    span = sp.get("over_s")
    over = f" over {span[0]:.1f}–{span[1]:.1f} s" if span else ""
    parts = [f"spec: {'met' if sp['met'] else 'NOT met'}{over}"]
    if metrics["status"] != "ok":
        parts.append(f"the run stopped: {metrics['status']}")
    missed = metrics.get("criteria_failed") or []
    parts.append(f"success: {metrics['success']}" + (f" (missed: {', '.join(missed)})" if missed else ""))
    return "; ".join(parts) + f"; wall {metrics['wall_time_s']:.2f} s (simulation)"


def _cmd_run(args) -> int:
    from .core.episode import STOPPED
    from .core.loop import RunInterrupted, build_controller
    from .core.scenario import load_scenario, with_impedance
    from .output.run_to_dir import RunOutputError, run_to_dir
    from .output.rundir import prepare_run_dir

    realtime = _live_flags(args)
    scenario = with_impedance(load_scenario(args.scenario), args.impedance)
    options = parse_sets(args.set)
    if scenario.spatial:
        return _cmd_run_spatial(args, scenario, options)
    loaded = build_controller(scenario, args.controller, options, allow_code=args.allow_code)
    if args.camera is not None and not args.video:
        raise _BadInput(f"--camera {args.camera} picks the video's camera: add --video (or drop --camera)")
    camera = args.camera or "tracking"
    if args.video:
        _check_camera(camera, scenario.variant)
    if args.out and args.no_output:
        raise _BadInput(f"--no-output writes nothing: drop --out {args.out} (or --no-output)")
    out = None
    if not args.no_output:
        out = prepare_run_dir(Path(args.out or default_run_dir(scenario.name, loaded.name, args)), args.force)
    _say_if_compiling()
    view = _live_view(args) if args.live else None
    try:
        result = run_to_dir(scenario, loaded, args.seed, out, mcap=not args.no_mcap, video=args.video, camera=camera,
                            debug=args.debug, live=view, realtime=realtime, live_wait=args.live_wait)  # fmt: skip
    except RunInterrupted as exc:
        print(_summary(exc.result.metrics))
        print(f"interrupted: {exc.result.message}; partial results kept", file=sys.stderr)
        return EXIT_INTERRUPTED
    except RunOutputError as exc:
        print(_summary(exc.result.metrics))
        kept = _wrote(out) if out is not None else ""
        print(f"error: {exc}" + (f" ({kept.replace('wrote', 'kept', 1)})" if kept else ""), file=sys.stderr)
        return EXIT_OUTPUT
    finally:
        if view is not None:
            view.close()  # nothing listens once the run has ended, however it ended
    metrics = result.metrics
    print(_summary(metrics))
    if out is not None:
        print(_wrote(out))
    if result.status in STOPPED:
        print(f"error: {result.message}", file=sys.stderr)
        return EXIT_DIVERGED
    if not metrics["success"]:
        missed = ", ".join(metrics.get("criteria_failed", []))
        print(f"failed: the run finished but missed its success criterion ({metrics['success_criterion']}); "
              f"missed: {missed}", file=sys.stderr)  # fmt: skip
        return EXIT_FAILED
    return 0


def _live_flags(args) -> float:
    """The pacing factor of ``run`` (``--realtime``; 1 with ``--live``, else 0: unpaced); the live-view flags
    need ``--live``."""
    if not args.live:
        given = [f for f, v in (("--port", args.port), ("--live-host", args.live_host), ("--live-wait", args.live_wait))
                 if v not in (None, False)]  # fmt: skip
        if given:
            raise _BadInput(f"{', '.join(given)} set up the live view: add --live (or drop {given[0]})")
    if args.realtime is not None:
        return args.realtime
    return 1.0 if args.live else 0.0


def _live_view(args):
    """The live view of ``run --live``, listening; its address printed (and a warning for another interface)."""
    from .output.live import DEFAULT_PORT, LOOPBACK, LiveError, LiveView
    from .resources import layout_path

    host = args.live_host or LOOPBACK
    if host != LOOPBACK:
        print(f"warning: --live-host {host}: the live view listens beyond this machine; anyone who can reach "
              f"{host} can watch the run (no authentication)", file=sys.stderr)  # fmt: skip
    try:
        view = LiveView(host, DEFAULT_PORT if args.port is None else args.port)
    except LiveError as exc:
        raise _BadInput(f"{exc} (another live run? --port 0 picks a free port)") from None
    wait = "; waiting for a viewer before the run starts" if args.live_wait else ""
    print(f"live view: {view.url} (Foxglove: {view.foxglove_url()} ; Lichtblick: Open connection > Foxglove "
          f"WebSocket > {view.url}; layout {layout_path(camera=args.video)}){wait}", flush=True)  # fmt: skip
    return view


def _cmd_run_spatial(args, scenario, options: dict) -> int:
    """``run`` on a spatial scenario (docs/spatial_model.md): metrics.json, scenario.toml, trajectory.npz, plots/,
    run.mcap (/tf, /scene, /log) and with ``--video`` video.mp4, all written from the recorded rows after the run."""
    from .controllers.loading import ControllerError
    from .controllers.spatial_loading import load_spatial_controller
    from .core.spatial_run import run_spatial, save_spatial
    from .output.rundir import prepare_run_dir

    if args.camera is not None and not args.video:
        raise _BadInput(f"--camera {args.camera} picks the video's camera: add --video (or drop --camera)")
    if args.live:
        raise _BadInput(f"{scenario.source}: the spatial robot has no live view yet (docs/spatial_model.md)")
    camera = args.camera or "tracking"
    if args.video:
        _check_camera(camera, scenario.variant, spatial=True)
    if args.out and args.no_output:
        raise _BadInput(f"--no-output writes nothing: drop --out {args.out} (or --no-output)")
    spec = args.controller or scenario.controller
    if args.controller is None and ":" in spec and not args.allow_code:
        raise ControllerError(f"{scenario.source}: [control] controller = {spec!r} would import and run code; a "
                              "scenario file is data: allow it with --allow-code")  # fmt: skip
    base = scenario.controller_options if spec == scenario.controller else {}
    loaded = load_spatial_controller(scenario.resolve_controller(spec), {**base, **options})
    out = None
    if not args.no_output:
        out = prepare_run_dir(Path(args.out or default_run_dir(scenario.name, loaded.name, args)), args.force)
    result = run_spatial(scenario, loaded, args.seed)
    m = result.metrics
    print(_spatial_summary(m))
    if out is not None:
        save_spatial(result, out, mcap=not args.no_mcap, video=args.video, camera=camera, plots=True)
        print(_wrote(out))
    if result.status in ("force_limit", "diverged", "controller_error"):
        print(f"error: {result.message}", file=sys.stderr)
        return EXIT_DIVERGED
    if not m["success"]:
        print(f"failed: the run finished but missed its success criterion ({m['success_criterion']}); missed: "
              f"{', '.join(m['criteria_failed'])}", file=sys.stderr)  # fmt: skip
        return EXIT_FAILED
    return 0


def _spatial_summary(m: dict) -> str:
    """A spatial run's table per stage: the largest error over the three axes of each spec quantity."""
    keys = (("position_m", "pos [m]"), ("orientation_rad", "orient [rad]"), ("attitude_rad", "attitude [rad]"))
    rows = [f"{'stage':<10} " + " ".join(f"{h:>14}" for _, h in keys) + f" {'e_F mean [N]':>13}"]
    for s in m["stages"]:
        e = s["errors"]
        cells = ["-" if e[k] is None else f"{max(e[k]):.2e}" for k, _ in keys]
        f = "-" if e["force_n"] is None else f"{e['force_n']['mean']:.3f}"
        rows.append(f"{s['name']:<10} " + " ".join(f"{c:>14}" for c in cells) + f" {f:>13}")
    sp = m["spec"]
    missed = m["criteria_failed"]
    miss = f" (missed: {', '.join(missed)})" if missed else ""
    rows.append(f"spec (1e-3 m, 1e-3 rad per axis): {'met' if sp['met'] else 'NOT met'}; linear momentum drift in "
                f"contact {m['linear_momentum_drift_in_contact']:.1e} kg m/s; success: {m['success']}{miss}; "
                f"wall {m['wall_time_s']:.2f} s")  # fmt: skip
    return "\n".join(rows)


def default_run_dir(scenario: str, controller: str, args) -> str:
    """``runs/<scenario>-<controller>`` plus every given option that changes the result (``--impedance``,
    ``--seed``, ``--set``), so that different runs never share a folder:
    ``runs/insertion_constant_friction-nominal_rbf-virtual-seed3-omega=30.0``."""
    parts = [scenario, _slug(controller)]
    if getattr(args, "impedance", None):
        parts.append(args.impedance)
    if args.seed is not None:
        parts.append(f"seed{args.seed}")
    for item in getattr(args, "set", None) or ():
        key, _, value = item.partition("=")
        parts.append(_slug(f"{key.strip()}={value.strip()}"))
    name = "-".join(parts)
    if len(name) > 120:  # a folder name within file-system limits, still unique
        import hashlib

        name = name[:100] + "-" + hashlib.sha256(name.encode()).hexdigest()[:12]
    return f"runs/{name}"


def _wrote(out: Path) -> str:
    """One line naming every file written into the run folder."""
    files = sorted(str(p.relative_to(out)) for p in out.rglob("*") if p.is_file() and not p.name.startswith("."))
    return f"wrote {out}: {', '.join(files)}"


def _say_if_compiling() -> None:
    """The first run with these sources compiles the controller's kernels (numba): say so instead of a blank
    screen."""
    from .model._jit import CACHE_DIR, prune_caches

    if not any(CACHE_DIR.rglob("*.nbi")):
        prune_caches()
        print("compiling the controller's kernels once (first run of these sources, about 15 s) ...",
              file=sys.stderr, flush=True)  # fmt: skip


def _slug(label: str) -> str:
    """A controller label as a folder-name part: ``path/to/my_ctrl.py:TaskPD`` -> ``my_ctrl.TaskPD``."""
    where, sep, name = label.rpartition(":")
    if sep:
        label = f"{Path(where).stem if where.endswith('.py') else where}.{name}"
    return "".join(c if c.isalnum() or c in "._-=" else "_" for c in label)


def parse_sets(items: list[str] | None) -> dict:
    """``--set KEY=VALUE`` (repeatable) as controller options: VALUE is a TOML value (``30.0``, ``[1, 2]``,
    ``true``, ``'text'``); one that is not valid TOML is taken as a string. A dotted KEY sets a nested table
    (``admittance.K_Bt=8000``)."""
    out: dict = {}
    for item in items or ():
        key, sep, text = item.partition("=")
        key = key.strip()
        if not sep or not key or any(not p.isidentifier() for p in key.split(".")):
            raise _BadInput(f"--set {item!r}: expected KEY=VALUE with KEY a name (dotted for a table)")
        try:
            value = tomllib.loads(f"v = {text.strip()}")["v"]
        except tomllib.TOMLDecodeError:
            value = text.strip()
        *parents, leaf = key.split(".")
        table = out
        for p in parents:
            table = table.setdefault(p, {})
            if not isinstance(table, dict):
                raise _BadInput(f"--set {item!r}: {p} is set to a value and to a table")
        table[leaf] = value
    return out


class _BadInput(ValueError):
    pass


def _check_camera(name: str, variant: str, spatial: bool = False) -> None:
    if spatial:
        import mujoco

        from .sim.spatial_model import load_spatial_model

        m = load_spatial_model(variant)[0]
        names = [mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_CAMERA, i) for i in range(m.ncam)]
    else:
        from .sim.mjcf import camera_names

        names = camera_names(variant)
    if name not in names:
        raise _BadInput(f"unknown camera {name!r}; the scene has: {', '.join(names)}")


def compare_controllers(scenario, given: str | None) -> list[str]:
    """The names ``compare --controllers`` gives (comma-separated), or without it the robot's own bundled set:
    :data:`COMPARE_DEFAULT` for the planar robot, every bundled spatial controller for a spatial scenario."""
    if given is None:
        from .controllers.spatial_loading import SPATIAL_CONTROLLERS

        given = ",".join(SPATIAL_CONTROLLERS) if scenario.spatial else COMPARE_DEFAULT
    return [c.strip() for c in given.split(",")]


def _cmd_compare(args) -> int:
    from .core.episode import STOPPED
    from .core.loop import build_controller
    from .core.scenario import load_scenario
    from .output.rundir import prepare_run_dir
    from .rigs.compare import compare

    scenario = load_scenario(args.scenario)
    names = compare_controllers(scenario, args.controllers)
    if not any(names):
        raise _BadInput("--controllers: give at least one controller")
    if not all(names):
        raise _BadInput(f"--controllers {args.controllers!r}: an empty name (a doubled or trailing comma)")
    if scenario.spatial:
        return _compare_spatial(args, scenario, names)
    for c in names:
        ctrl, _, mode = c.partition("@")
        build_controller(scenario, ctrl)
        if mode and mode not in IMPEDANCE_MODES[1:]:
            raise _BadInput(f"{c}: impedance after '@' must be {' or '.join(map(repr, IMPEDANCE_MODES[1:]))}")
    seed = "" if args.seed is None else f"-seed{args.seed}"
    out = prepare_run_dir(Path(args.out or f"runs/compare-{scenario.name}{seed}"), args.force)
    table = compare(scenario, names, out, seed=args.seed, mcap=not args.no_mcap)
    print(table["markdown"])
    print(f"wrote {out}/comparison.md, {out}/comparison.json")
    return EXIT_DIVERGED if any(r["status"] in STOPPED for r in table["runs"].values()) else 0


def _compare_spatial(args, scenario, names: list[str]) -> int:
    """``compare`` on a spatial scenario (:mod:`spacerobot_mj.rigs.spatial_compare`)."""
    from .controllers.spatial_loading import load_spatial_controller
    from .output.rundir import prepare_run_dir
    from .rigs.spatial_compare import spatial_compare

    for c in names:
        if "@" in c:
            raise _BadInput(f"{c}: the spatial controllers have no '@' impedance reading (docs/spatial_model.md)")
        load_spatial_controller(c)  # an unknown name fails here, before any run
    seed = "" if args.seed is None else f"-seed{args.seed}"
    out = prepare_run_dir(Path(args.out or f"runs/compare-{scenario.name}{seed}"), args.force)
    table = spatial_compare(scenario, names, out, seed=args.seed, mcap=not args.no_mcap)
    print(table["markdown"])
    print(f"wrote {out}/comparison.md, {out}/comparison.json")
    return EXIT_DIVERGED if any(r["status"] in ("force_limit", "diverged", "controller_error")
                                for r in table["runs"].values()) else 0  # fmt: skip


def _cmd_list(args) -> int:
    from .controllers import DEFAULT_CONTROLLER, REGISTRY
    from .core.scenario import bundled_scenarios, resolve_path

    print("scenarios:")
    for name in bundled_scenarios():
        with open(resolve_path(name), "rb") as f:
            raw = tomllib.load(f)
        print(f"  {name:<30} {raw.get('description', '')}")
    print("controllers:")
    for name, entry in REGISTRY.items():
        print(f"  {name:<16} {entry.description}{'  [default]' if name == DEFAULT_CONTROLLER else ''}")
    print("  (or your own: --controller path/to/file.py:Name or package.module:Name, docs/controllers.md)")
    from .controllers.spatial_loading import SPATIAL_CONTROLLERS

    print('spatial controllers (model = "spatial_robot"):')
    for name, (_, description) in SPATIAL_CONTROLLERS.items():
        print(f"  {name:<16} {description}")
    return 0


def _cmd_report(args) -> int:
    from .rigs.report import write_report

    path = write_report(Path(args.out), Path(args.runs), seed=args.seed)
    print(f"wrote {path}")
    return 0


def _cmd_friction(args) -> int:
    from .core.scenario import load_scenario
    from .output.rundir import prepare_run_dir, write_json_atomic
    from .rigs.calibrate import calibrate_scenario, summary_lines

    scenario = load_scenario(args.scenario)
    if scenario.spatial:
        from .rigs.spatial_calibrate import calibrate_spatial_scenario as calibrate_scenario  # noqa: F811
    out = prepare_run_dir(Path(args.out or f"runs/friction-{scenario.name}"), args.force)
    try:
        result = calibrate_scenario(scenario, out, args.dt)
    except ValueError as exc:
        raise _BadInput(str(exc)) from None
    write_json_atomic(out / "friction.json", result)
    print("\n".join(summary_lines(result)))
    print(f"wrote {out}/friction.json" + ("" if scenario.spatial else f", {out}/friction.png"))
    return 0


def _cmd_render(args) -> int:
    from .core.scenario import load_scenario
    from .output.video import render_saved_run

    if not (Path(args.run_dir) / "trajectory.npz").exists():
        raise _BadInput(f"{args.run_dir}: no trajectory.npz; is this a run directory written by 'spacerobot-mj run'?")
    toml = Path(args.run_dir) / "scenario.toml"
    sc = load_scenario(toml) if toml.exists() else None
    spatial = sc is not None and sc.spatial
    _check_camera(args.camera, sc.variant if sc is not None and spatial else "insertion", spatial=spatial)
    path = render_saved_run(Path(args.run_dir), fps=args.fps, camera=args.camera)
    print(f"wrote {path}")
    return 0


def _cmd_study(args) -> int:
    from .study import StudyError, rerun, run_study

    try:
        if args.study == "rerun":
            if len(args.rerun) != 2 or not args.rerun[1].isdigit():
                raise _BadInput("usage: spacerobot-mj study rerun DIR RUN_ID [--out RUNDIR] [--video] [--no-mcap]")
            out, _, differ = rerun(
                args.rerun[0],
                int(args.rerun[1]),
                args.out,
                not args.no_mcap,
                args.video,
                args.force,
                allow_code=args.allow_code,
            )
            print(f"wrote {out}/metrics.json" + ("" if args.no_mcap else f", {out}/run.mcap") + f", {out}/plots/")
            if differ:
                why = [d for d in differ if " -> " in d]  # what changed since the row ran (study.execute._why)
                cols = [d for d in differ if " -> " not in d]
                reason = (
                    "; why: " + "; ".join(why)
                    if why
                    else ("; the package versions, platform and controller source are those of the row")
                )
                print(f"error: metrics differ from the stored row: {', '.join(cols[:10])}{reason}", file=sys.stderr)
                return 1
            print(f"metrics identical to row {args.rerun[1]} of {args.rerun[0]}")
            return 0
        if args.rerun:
            raise _BadInput(f"unexpected arguments after the study file: {' '.join(args.rerun)}")
        res = run_study(args.study, args.out, args.workers, args.scheduler, args.resume, args.force,
                        allow_code=args.allow_code)  # fmt: skip
    except StudyError as exc:
        raise _BadInput(str(exc)) from None
    for c, s in res.summary["controllers"].items():
        lo, hi = s["success_ci95"]
        print(f"{c}: success {100 * s['success_rate']:.1f} % [{100 * lo:.1f}, {100 * hi:.1f}] of {s['runs']} runs")
    short = f" ({res.lost} interrupted on their workers, not kept)" if res.lost else ""
    print(f"{res.ran} runs{short} in {res.wall_s:.1f} s; wrote {res.out}/results.parquet, summary.json, summary.md, "
          "plots/")  # fmt: skip
    return 0


def _cmd_smoke(args) -> int:
    import mujoco

    from .model import plug_pose
    from .sim import load_model, truth_params

    model, ix = load_model()
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, 0)
    steps = round(args.seconds / model.opt.timestep)
    mujoco.mj_step(model, data, steps)
    X = plug_pose(truth_params(model), data.qpos[ix.qpos_theta])
    p = model.body_subtreemass[ix.body_carrier] * data.subtree_linvel[ix.body_carrier, :2]
    print(f"stepped {steps} steps; X = {np.array2string(X, precision=6)}; |P| = {np.linalg.norm(p):.3e} kg m/s")
    return 0


def _cmd_jamming(args) -> int:
    import time
    from dataclasses import replace

    from .rigs.jamming_study import JammingStudy, run_jamming_study, summary_lines, write_jamming_study

    def floats(text: str, what: str) -> tuple[float, ...]:
        try:
            out = tuple(float(v) for v in text.split(",") if v.strip())
        except ValueError:
            raise _BadInput(f"{what}: expected comma-separated numbers, got {text!r}") from None
        if not out:
            raise _BadInput(f"{what}: expected at least one number, got {text!r}")
        return out

    study = JammingStudy.quick() if args.quick else JammingStudy()
    kw: dict = {}
    if args.clearance:
        kw["clearances"] = floats(args.clearance, "--clearance")
        kw["boundary_c"] = kw["clearances"][0]
    if args.tilts:
        kw["tilts_deg"] = floats(args.tilts, "--tilts")
    if args.cases:
        pairs = [floats(c.replace(":", ","), "--cases") for c in args.cases.split(",") if c.strip()]
        if not pairs or any(len(p) != 2 for p in pairs):
            raise _BadInput(f"--cases: expected MU:LAMBDA[,MU:LAMBDA...], got {args.cases!r}")
        kw["cases"] = tuple((p[0], p[1]) for p in pairs)
    study = replace(study, **kw)
    try:
        study.validate()
    except ValueError as exc:
        raise _BadInput(str(exc)) from None
    t0 = time.perf_counter()
    result = run_jamming_study(study)
    paths = write_jamming_study(result, Path(args.out))
    print("\n".join(summary_lines(result)))
    print(f"wrote {', '.join(str(p) for p in paths)} in {time.perf_counter() - t0:.1f} s")
    return 0


class _Parser(argparse.ArgumentParser):
    """argparse with a one-line error (its usage block is several lines; ``--help`` shows it)."""

    def error(self, message: str):
        self.exit(EXIT_BAD_INPUT, f"error: {self.prog}: {message} (see {self.prog} --help)\n")


def _number(kind, low: float, high: float, what: str):
    """An argparse type: a finite ``kind`` in [low, high]."""

    def parse(text: str):
        try:
            v = kind(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected {what}, got {text!r}") from None
        if not (low <= v <= high):  # also rejects nan
            raise argparse.ArgumentTypeError(f"expected {what}, got {text!r}")
        return v

    return parse


_SEED = _number(int, 0, 2**63 - 1, "a seed, an integer >= 0")
_FPS = _number(int, 1, 240, "frames per second, an integer in 1..240")
_SECONDS = _number(float, 0.0, 3600.0, "a time in [0, 3600] s")
_PORT = _number(int, 0, 65535, "a TCP port in 0..65535 (0: a free one)")
_FACTOR = _number(float, 0.0, 1e6, "a real-time factor >= 0 (0: as fast as it can)")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="spacerobot-mj", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)

    p = sub.add_parser("run", help="run a scenario; writes metrics.json, run.mcap, plots/ and scenario.toml")
    p.add_argument("scenario", help="a scenario file, or a bundled name without .toml (see 'list')")
    p.add_argument(
        "--controller",
        help="override the scenario's controller: a name (see 'list'), path/to/file.py:Name or package.module:Name "
        "(a file or module is imported: its code runs)",
    )
    p.add_argument(
        "--set", action="append", metavar="KEY=VALUE",
        help="a controller option (repeatable), VALUE a TOML value, e.g. --set omega=30.0 --set 'kp=[400.0, 8000.0]'",
    )  # fmt: skip
    p.add_argument("--out", help="output directory (default runs/<scenario>-<controller>)")
    p.add_argument("--seed", type=_SEED, help="override the scenario's seed (sensor noise)")
    p.add_argument(
        "--video",
        action="store_true",
        help="render video.mp4 and, planar robot, the MCAP's /camera topic (MUJOCO_GL=egl)",
    )
    p.add_argument("--no-mcap", action="store_true", help="do not write run.mcap")
    p.add_argument("--camera", help="MJCF camera for --video (default tracking, or hole_closeup); needs --video")
    p.add_argument("--no-output", action="store_true", help="write nothing, print the summary only")
    p.add_argument(
        "--allow-code",
        action="store_true",
        help="let the scenario file name a controller file or module (importing it runs its code)",
    )
    p.add_argument(
        "--debug",
        action="store_true",
        help="let a controller's exception propagate (for a debugger), after the files are closed",
    )
    p.add_argument("--force", action="store_true", help="overwrite an existing output directory")
    p.add_argument(
        "--impedance", choices=IMPEDANCE_MODES[1:],
        help="switch every impedance stage to this reading (virtual: the paper's F_ref = 0)",
    )  # fmt: skip
    p.add_argument("--live", action="store_true",
                   help="watch it while it runs: a Foxglove WebSocket server on 127.0.0.1 (Foxglove, Lichtblick) "
                   "streaming the MCAP's topics, paced to real time")  # fmt: skip
    p.add_argument("--port", type=_PORT, help="--live: the TCP port (default 8765; 0: a free one)")
    p.add_argument(
        "--live-host", metavar="HOST", help="--live: listen on HOST instead of 127.0.0.1 (warns: anyone can watch)"
    )
    p.add_argument("--live-wait", action="store_true", help="--live: wait for the first viewer before the run starts")
    p.add_argument("--realtime", type=_FACTOR, nargs="?", const=1.0, metavar="FACTOR",
                   help="pace the run to FACTOR x real time (alone: 1; default 1 with --live, else unpaced; "
                   "0: as fast as it can); results are the same")  # fmt: skip
    p.set_defaults(func=_cmd_run)

    p = sub.add_parser("compare", help="run several controllers; writes comparison.md/json like Tables 3-5")
    p.add_argument("scenario")
    p.add_argument(
        "--controllers", default=None,
        help=f"comma-separated names (default {COMPARE_DEFAULT}; a spatial scenario: its bundled controllers); "
        "NAME@virtual runs NAME with the paper's virtual impedance",
    )  # fmt: skip
    p.add_argument("--out", help="output directory (default runs/compare-<scenario>)")
    p.add_argument("--seed", type=_SEED, help="override the scenarios' seed (sensor noise)")
    p.add_argument("--no-mcap", action="store_true")
    p.add_argument("--force", action="store_true")
    p.set_defaults(func=_cmd_compare)

    p = sub.add_parser("list", help="bundled scenarios and controllers")
    p.set_defaults(func=_cmd_list)

    p = sub.add_parser("report", help="regenerate docs/reproduction.md (Tables 3-5 beside the paper's)")
    p.add_argument("--out", default="docs/reproduction.md")
    p.add_argument("--runs", default="runs/report", help="where the comparison runs are kept")
    p.add_argument("--seed", type=_SEED, help="override the scenarios' seed (sensor noise)")
    p.set_defaults(func=_cmd_report)

    p = sub.add_parser("friction", help="measure the hole's friction with an ideal test servo; writes friction.json")
    p.add_argument("scenario")
    p.add_argument("--out", help="output directory (default runs/friction-<scenario>)")
    p.add_argument("--dt", type=float, nargs="+", default=[], help="physics dt [s] to measure at too")
    p.add_argument("--force", action="store_true")
    p.set_defaults(func=_cmd_friction)

    p = sub.add_parser("render", help="render video.mp4 of a saved run again (from its trajectory.npz)")
    p.add_argument("run_dir")
    p.add_argument("--fps", type=_FPS, default=30, help="frames per second (default 30)")
    p.add_argument("--camera", default="tracking", help="MJCF camera: tracking or hole_closeup")
    p.set_defaults(func=_cmd_render)

    p = sub.add_parser("jamming", help="quasi-static jamming rig (plug alone, clearance hole); writes jamming.json")
    p.add_argument("--out", default="runs/jamming", help="output directory (default runs/jamming)")
    p.add_argument("--quick", action="store_true", help="the acceptance protocol's rows only, coarser bisection")
    p.add_argument("--clearance", help="clearance ratios (D-d)/D, comma-separated, in (0, 0.5) (default 0.01,0.02)")
    p.add_argument("--tilts", help="two-point onset tilts [deg], comma-separated, below arccos(d/D)")
    p.add_argument("--cases", help="boundary cases MU:LAMBDA, comma-separated (default 0.5:2,0.5:4,0.3:2,0.3:4,0.3:8)")
    p.set_defaults(func=_cmd_jamming)

    p = sub.add_parser("study", help="run a study (dispersed runs on Dask); 'study rerun DIR RUN_ID' redoes one")
    p.add_argument("study", help="a study file (docs/studies.md), or 'rerun'")
    p.add_argument("rerun", nargs="*", metavar="DIR RUN_ID", help="with 'rerun': the study directory and a run_id")
    p.add_argument("--out", help="study: output directory (default runs/study-<name>); rerun: DIR/reruns/<id>")
    p.add_argument("--workers", type=int, help="local worker processes (default: one per core)")
    p.add_argument("--scheduler", help="use an existing Dask cluster, tcp://HOST:PORT")
    p.add_argument("--resume", action="store_true", help="continue the study in --out, skipping finished runs")
    p.add_argument("--force", action="store_true", help="overwrite an existing output directory")
    p.add_argument("--video", action="store_true", help="rerun: render video.mp4 too")
    p.add_argument("--no-mcap", action="store_true", help="rerun: do not write run.mcap")
    p.add_argument(
        "--allow-code",
        action="store_true",
        help="let the study file name controller files or modules (importing them runs their code)",
    )
    p.set_defaults(func=_cmd_study)

    p = sub.add_parser("smoke", help="step the ground-truth model with zero torques")
    p.add_argument("--seconds", type=_SECONDS, default=1.0, help="simulated time [s] (default 1)")
    p.set_defaults(func=_cmd_smoke)
    return parser


def main(argv: list[str] | None = None) -> int:
    from .controllers.loading import ControllerError
    from .core.errors import OutputError, ScenarioError
    from .core.interrupts import GUARD
    from .output.rundir import OutputExistsError, release_run_dirs, remove_created_run_dirs

    args = build_parser().parse_args(argv)
    # Ctrl-C and SIGTERM: deferred out of log-record writes, then raised (KeyboardInterrupt or
    # Terminated); the run loop stops within one control step and the sinks close their files.
    guarded = GUARD.acquire()
    try:
        return args.func(args)
    except (ScenarioError, OutputExistsError, ControllerError, _BadInput) as exc:
        remove_created_run_dirs()  # no empty folder left by bad input (a folder with a file in it stays)
        print(f"error: {_one_line(exc)}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except BrokenPipeError:  # the reader of stdout has gone (| head): nothing more to say, nothing went wrong
        _quiet_stdout()
        return 0
    except (OutputError, OSError) as exc:  # an output fault, not bad input: what was written stays
        print(f"error: {_one_line(OutputError.of(exc))}", file=sys.stderr)
        return EXIT_OUTPUT
    except (KeyboardInterrupt, SystemExit) as exc:
        if isinstance(exc, SystemExit) and exc.code in (0, None):
            raise
        print("interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    finally:
        release_run_dirs()
        if guarded:
            GUARD.release()


def _one_line(exc: BaseException) -> str:
    return " ".join(str(exc).split())


def _quiet_stdout() -> None:
    """Point stdout at /dev/null: the flush at exit would hit the closed pipe again."""
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
    except (OSError, ValueError):
        pass


def console_main() -> NoReturn:
    """The ``spacerobot-mj`` program: :func:`main`, then :func:`exit_now` with its exit status."""
    exit_now(main())


def exit_now(code: int) -> NoReturn:
    """End the program with ``code`` without the interpreter's teardown of its modules (numba, mujoco, numpy:
    0.1-0.25 s of every command, after the last file was written). The command has closed its files and joined
    its child processes by then; the atexit handlers still run, and stdout and stderr are flushed, Python's and
    C's (MuJoCo prints through C stdio, fully buffered into a pipe). A thread that would keep the program alive
    (non-daemon; concurrent.futures' workers are) gets the ordinary exit instead, with its own exit hooks."""
    if any(t is not threading.main_thread() and not t.daemon for t in threading.enumerate()):
        sys.exit(code)
    atexit._run_exitfuncs()
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError):  # a closed pipe (| head): nothing more to say to it
            pass
    import ctypes

    ctypes.CDLL(None).fflush(None)  # C stdio's buffers: os._exit skips the C library's exit
    os._exit(code)


if __name__ == "__main__":
    console_main()
