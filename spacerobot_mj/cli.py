"""Command-line entry point: wires stages together, holds no physics (STYLE.md rule 12)."""

from __future__ import annotations

import argparse
import sys


def _smoke(args: argparse.Namespace) -> int:
    import mujoco
    import numpy as np

    from .model import plug_pose
    from .sim import load_model, truth_params

    model, ix = load_model()
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, 0)
    params = truth_params(model)
    steps = round(args.seconds / model.opt.timestep)
    mujoco.mj_step(model, data, steps)
    X = plug_pose(params, data.qpos[ix.qpos_theta])
    p = model.body_subtreemass[ix.body_carrier] * data.subtree_linvel[ix.body_carrier, :2]
    print(f"stepped {steps} steps; X = {np.array2string(X, precision=6)}; |P| = {np.linalg.norm(p):.3e} kg m/s")
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="spacerobot-mj", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)
    p = sub.add_parser("smoke", help="step the ground-truth model with zero torques")
    p.add_argument("--seconds", type=float, default=1.0, help="simulated time [s]")
    p.set_defaults(func=_smoke)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    return args.func(args)


if __name__ == "__main__":
    sys.exit(main())
