"""The controller package never imports MuJoCo: observations in, torques out, the one boundary with the truth."""

import subprocess
import sys


def test_controller_package_does_not_import_mujoco():
    code = (
        "import sys, spacerobot_mj.model, spacerobot_mj.controllers; "
        "bad = [m for m in sys.modules if m == 'mujoco' or m.startswith('mujoco.')]; "
        "print(bad); sys.exit(1 if bad else 0)"
    )
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert r.returncode == 0, r.stdout + r.stderr


def test_public_api_resolves():
    import spacerobot_mj
    import spacerobot_mj.controllers
    import spacerobot_mj.model
    import spacerobot_mj.output
    import spacerobot_mj.sim

    for mod in (
        spacerobot_mj,
        spacerobot_mj.model,
        spacerobot_mj.controllers,
        spacerobot_mj.sim,
        spacerobot_mj.output,
    ):
        for name in mod.__all__:
            assert getattr(mod, name) is not None, f"{mod.__name__}.{name}"


def test_kernel_cache_is_keyed_by_every_kernel_source(tmp_path):
    """Every module with a compiled kernel feeds the cache key, and an edit to any of them changes it (numba's
    own cache would keep a stale callee from another file)."""
    from pathlib import Path

    import spacerobot_mj
    from spacerobot_mj.model._jit import KERNEL_SOURCES, sources_hash

    pkg = Path(spacerobot_mj.__file__).parent
    with_kernels = {p for p in pkg.rglob("*.py") if "@njit" in p.read_text(encoding="utf-8")}
    assert with_kernels and with_kernels <= set(KERNEL_SOURCES)
    copies = []
    for p in KERNEL_SOURCES:
        c = tmp_path / p.name
        c.write_bytes(p.read_bytes())
        copies.append(c)
    before = sources_hash(copies)
    for c in copies:  # an edit to any one of them, alone, changes the key
        text = c.read_bytes()
        c.write_bytes(text + b"\n# edited\n")
        assert sources_hash(copies) != before, c.name
        c.write_bytes(text)
    assert sources_hash(copies) == before  # and undoing it restores the key (no state, no time in it)
