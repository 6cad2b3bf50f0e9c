"""Acceptance protocol of the jamming rig (docs/jamming.md, "Acceptance"): MuJoCo contact against the
quasi-static theory of Simunovic 1979 / Whitney 1982 (spacerobot_mj.rigs.jamming_theory)."""

import json
import math

import numpy as np
import pytest

from spacerobot_mj.cli import main
from spacerobot_mj.rigs import jamming_theory as th
from spacerobot_mj.rigs.jamming import Rig, RigParams, bisect_boundary, classify, measure_two_point, measure_wedging
from spacerobot_mj.rigs.jamming_study import JammingStudy, run_jamming_study, write_jamming_study

ONSET_ABS_M = 20e-6  # two-point onset: wall-A penetration (~0.3 um at 0.3 N) amplified by 1/theta, plus 2.5 um/step
ONSET_REL = 0.01  # ... or 1 % of the depth, whichever is larger (the acceptance bar)
POINT_TOL = 0.02  # every bisected Y* within 2 % of lambda of the exact-geometry line (the bar; measured <= 0.6 %)
INTERCEPT_TOL = 0.05  # fitted intercept within 5 % of lambda of Whitney's lambda (small angle: 3.6 % at mu 0.3, l 2)
SLOPE_TOL = 0.03  # fitted slope within 3 % of Whitney's -mu (1 + lambda) (measured <= 0.7 %)
BISECT_TOL = 1e-3  # bisection to 0.1 % of lambda, well inside POINT_TOL
JAM_TRAVEL_M = 1e-5  # "jams": < 0.01 mm in 0.5 s (jam creep is a few um/s with these settings)
SLIDE_TRAVEL_M = 5e-3  # "slides": > 5 mm in 0.5 s (a slide runs in by tens of mm)
WEDGE_MIN_N = 0.5  # a wedged peg keeps both normal forces > 0.5 N at zero load (measured ~2 N after the squeeze)
WEDGE_DRIFT_M = 1e-6  # ... and moves < 1 um in 0.3 s (measured 0.3 um: elastic settling of the penetration)
RELEASED_N = 1e-9  # no wedging: the contacts open, forces are exactly zero (a contact that exists has > 1e-3 N)
SMALL_ANGLE_TOL = 2e-3  # exact line vs Whitney's at c = 1e-6 (tilt ~ 1e-4 rad): the O(theta) terms vanish

D_M = 0.020
X_MU = (-0.75, -0.5, 0.0, 0.5, 0.75)
CASES = [(0.5, 2.0), (0.5, 4.0), (0.3, 2.0), (0.3, 4.0), (0.3, 8.0)]


# --- theory (pure math) ---


def test_theory_geometry_is_self_consistent():
    D = th.hole_width(D_M, 0.01)
    for deg in (0.5, 1, 3, 5):
        t = math.radians(deg)
        l2 = th.two_point_depth(t, D_M, D)
        assert th.tilt_at_depth(l2, D_M, D) == pytest.approx(t, rel=1e-12)
        assert l2 * math.sin(t) + D_M * math.cos(t) == pytest.approx(D, rel=1e-12)  # tip corner on wall A
    assert th.max_tilt(D_M, D) == pytest.approx(math.sqrt(2 * 0.01), rel=0.01)  # theta_m ~ sqrt(2c)
    with pytest.raises(ValueError):
        th.two_point_depth(th.max_tilt(D_M, D) * 1.01, D_M, D)


def test_exact_line_tends_to_whitney_at_small_angle():
    D = th.hole_width(D_M, 1e-6)
    for mu, lam in CASES:
        X = np.array(X_MU) / mu
        Y = th.exact_line(X, lam * mu * D_M, D_M, D, mu)
        assert np.max(np.abs(Y - th.whitney_line(X, mu, lam))) / lam < SMALL_ANGLE_TOL
        f1, f2, _ = th.exact_contact_forces(0.0, lam * mu * D_M, D_M, D, mu)
        assert f1 + f2 == pytest.approx(1 / mu, rel=SMALL_ANGLE_TOL)  # z balance: F_z = mu (f1 + f2)
    P = th.whitney_parallelogram(0.5, 2.0)  # the line's end points are the diagram's vertices
    assert P[0, 1] == pytest.approx(th.whitney_line(-2.0, 0.5, 2.0))
    assert P[1, 1] == pytest.approx(th.whitney_line(2.0, 0.5, 2.0))


def test_wedging_condition_switches_at_lambda_one():
    D = th.hole_width(D_M, 0.01)
    assert th.wedging_possible(0.95 * 0.5 * D_M, D_M, D, 0.5)
    assert not th.wedging_possible(1.05 * 0.5 * D_M, D_M, D, 0.5)
    assert th.wedging_possible_small_angle(0.99) and not th.wedging_possible_small_angle(1.01)


# --- MuJoCo against the theory ---


@pytest.mark.parametrize("c", [0.01, 0.02])
def test_two_point_onset_depth(c):
    p = RigParams(c=c)
    for deg in (1.0, 2.0, 3.0, 5.0):
        depth, theta = measure_two_point(p, math.radians(deg))
        exact = th.tip_depth(theta, p.d, p.D)
        assert abs(depth - exact) <= max(ONSET_ABS_M, ONSET_REL * exact), (deg, depth, exact)


def _boundary(p: RigParams, lam: float) -> tuple[np.ndarray, np.ndarray]:
    rig = Rig(p)
    X = np.array(X_MU) / p.mu
    Y = np.array([bisect_boundary(rig, lam, x, tol=BISECT_TOL).Y_star for x in X])
    return X, Y


def _boundary_ok(p: RigParams, lam: float, X: np.ndarray, Y: np.ndarray) -> tuple[bool, str]:
    if not np.all(np.isfinite(Y)):
        return False, f"no bracket at X = {X[~np.isfinite(Y)]}"
    Ye = th.exact_line(X, lam * p.mu * p.d, p.d, p.D, p.mu)
    worst = float(np.max(np.abs(Y - Ye)) / lam)
    slope, intercept = np.polyfit(X, Y, 1)
    b = -p.mu * (1 + lam)
    msg = f"max point {worst:.4f} lambda, intercept {intercept:.4f}, slope {slope:.4f} vs {b:.4f}"
    ok = worst <= POINT_TOL and abs(intercept - lam) <= INTERCEPT_TOL * lam and abs(slope - b) <= SLOPE_TOL * abs(b)
    return ok, msg


@pytest.mark.slow
@pytest.mark.parametrize(("mu", "lam"), CASES)
def test_jamming_line(mu, lam):
    p = RigParams(mu=mu)
    X, Y = _boundary(p, lam)
    ok, msg = _boundary_ok(p, lam, X, Y)
    assert ok, msg


@pytest.mark.parametrize("lam", [2.0, 4.0])
def test_classification_margin(lam):
    rig = Rig(RigParams())
    l = lam * rig.p.mu * rig.p.d
    Y_star = th.exact_line(0.0, l, rig.p.d, rig.p.D, rig.p.mu)
    assert classify(rig, l, 0.0, 1.05 * Y_star, slid_m=1.0) < JAM_TRAVEL_M
    assert classify(rig, l, 0.0, 0.95 * Y_star, slid_m=SLIDE_TRAVEL_M) > SLIDE_TRAVEL_M


def test_wedging():
    rig = Rig(RigParams())
    w = measure_wedging(rig, 0.5)
    assert min(w.residual_normal_n) > WEDGE_MIN_N, w
    assert w.drift_m < WEDGE_DRIFT_M, w
    for lam in (1.2, 2.0):
        w = measure_wedging(rig, lam)
        assert max(w.residual_normal_n) < RELEASED_N, (lam, w)


def test_pyramidal_cone_breaks_the_line():
    """Negative control: the elliptic cone is required (docs/contact.md); a pyramidal cone must fail."""
    p = RigParams(mu=0.5, cone="pyramidal")
    X, Y = _boundary(p, 2.0)
    ok, msg = _boundary_ok(p, 2.0, X, Y)
    assert not ok, f"pyramidal cone passed the acceptance test ({msg}): is the rig still testing the settings?"


# --- the writer and the CLI ---


def test_jamming_json_rows(tmp_path):
    s = JammingStudy(clearances=(0.01,), tilts_deg=(2.0,), cases=((0.5, 2.0),), X_mu=(0.0,), wedging_lambdas=(0.5,))
    paths = write_jamming_study(run_jamming_study(s), tmp_path)
    doc = json.loads((tmp_path / "jamming.json").read_text())
    assert set(doc["two_point"][0]) >= {"theta_rad", "d_m", "D_m", "tip_depth_m"}
    assert set(doc["boundary"][0]) >= {"mu", "lambda", "X", "l_m", "d_m", "D_m", "Y_star"}
    assert set(doc["wedging"][0]) >= {"mu", "lambda", "residual_normal_n", "drift_m"}
    assert len(doc["wedging"][0]["residual_normal_n"]) == 2
    assert all(p.exists() for p in paths)


@pytest.mark.parametrize(
    "argv",
    [["--clearance", "0"], ["--clearance", "0.5"], ["--clearance", "0.01", "--tilts", "8.2"], ["--cases", "0:2"],
     ["--cases=-0.3:2"], ["--tilts", "two"]],
)  # fmt: skip
def test_cli_bad_input_exits_2(argv, tmp_path, capsys):
    assert main(["jamming", "--out", str(tmp_path), *argv]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("error: ") and "\n" not in err
    assert not (tmp_path / "jamming.json").exists()
