"""The controller package never imports MuJoCo: observations in, torques out, the one boundary with the truth."""

from tests.helpers import imported


def test_controller_package_does_not_import_mujoco():
    assert imported("import spacerobot_mj.model, spacerobot_mj.controllers") == []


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


# The layers of the package, bottom up: a module imports only from its own layer and those below it. Each
# subpackage's row in the README's layout table names it; `resources` (the package data) is below everything.
LAYERS = [
    {"resources"},
    {"model"},  # the controllers' own model of the robot: no MuJoCo
    {"controllers"},  # the protocol (Observation, Reference) and the laws: no MuJoCo
    {"sim"},  # ground truth: MuJoCo, the plant, the recorder
    {"core"},  # scenario, reference, the loop over an Episode, trajectory, metrics, sensing
    {"output"},  # run folders, MCAP, plots, video
    {"rigs", "study", "gym"},  # applications of the core
    {"cli"},
]
# Imports against the layering, each made where it is used, with its reason.
UPWARD = {
    ("core", "output"),  # RunResult.save() writes the run's files: imported when called
    ("rigs", "cli"),  # rigs/docs.py regenerates the README's exit-code list from the CLI's EXIT_CODES
    ("rigs", "study"),  # rigs/docs.py regenerates docs/studies.md's key list and docs/jamming.md's classes
}


def _imports_between_subpackages() -> set[tuple[str, str]]:
    """(importer, imported) subpackage pairs of every import inside the package, read from the sources."""
    import ast
    from pathlib import Path

    import spacerobot_mj

    root = Path(spacerobot_mj.__file__).parent
    edges = set()
    for f in root.rglob("*.py"):
        rel = f.relative_to(root).parts
        if len(rel) == 1:  # a top-level module: its own layer (cli, resources) or the package's __init__
            if rel[0] == "__init__.py":
                continue
            here = rel[0][:-3]
        else:
            here = rel[0]
        for node in ast.walk(ast.parse(f.read_text(encoding="utf-8"))):
            if isinstance(node, ast.ImportFrom) and node.level:
                parts = list(rel[:-1])[: len(rel) - node.level] + (node.module.split(".") if node.module else [])
            elif isinstance(node, ast.ImportFrom) and (node.module or "").startswith("spacerobot_mj."):
                parts = node.module.split(".")[1:]
            elif isinstance(node, ast.Import):
                names = [a.name.split(".") for a in node.names if a.name.startswith("spacerobot_mj.")]
                parts = names[0][1:] if names else []
            else:
                continue
            if parts and parts[0] != here:
                edges.add((here, parts[0]))
    return edges


def test_no_module_imports_from_a_layer_above_its_own():
    level = {name: i for i, layer in enumerate(LAYERS) for name in layer}
    edges = _imports_between_subpackages()
    assert {a for a, _ in edges} | {b for _, b in edges} <= set(level), "a subpackage missing from LAYERS"
    upward = {(a, b) for a, b in edges if level[b] > level[a] or (level[b] == level[a])}
    assert upward == UPWARD, f"imports against the layering: {sorted(upward - UPWARD)}; gone: {sorted(UPWARD - upward)}"


def test_the_readme_layout_names_every_subpackage():
    from pathlib import Path

    import spacerobot_mj

    root = Path(spacerobot_mj.__file__).parent
    subpackages = {p.name for p in root.iterdir() if (p / "__init__.py").exists()}
    readme = (root.parent / "README.md").read_text(encoding="utf-8")
    rows = [
        line for line in readme.split("## Layout", 1)[-1].split("\n## ", 1)[0].splitlines() if line.startswith("| `")
    ]
    named = {name.strip("/") for line in rows for name in line.split("|")[1].split("`")[1::2]}
    assert subpackages <= named, f"the README's layout lacks {sorted(subpackages - named)}"
