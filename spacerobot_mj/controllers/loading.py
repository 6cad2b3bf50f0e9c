"""Finding and building a controller: a bundled or registered name, ``file.py:Name`` or ``package.module:Name``.

``Name`` is a class or a factory; it is called with the options as keyword arguments (from a scenario's
``[control] options`` and ``--set KEY=VALUE``). Options are checked against its parameters before the call:
an unknown option, a wrong type, an import error or a missing name is one :class:`ControllerError` line
naming what is valid. Loading from a file or module runs its code.

A factory or class with ``needs_truth = True`` (the bundled oracle) is given the true parameters in
``reset(belief, dt)``; every other controller gets the scenario's belief.
"""

from __future__ import annotations

import difflib
import hashlib
import importlib
import importlib.util
import inspect
import sys
import types
import typing
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

__all__ = ["ControllerError", "ControllerEntry", "LoadedController", "REGISTRY", "load_controller",
           "register_controller", "check_options", "describe", "source_of"]  # fmt: skip


class ControllerError(ValueError):
    """A controller cannot be found, built or given its options; the message is one line."""


@dataclass(frozen=True)
class ControllerEntry:
    """A registered controller: its factory (called with the options), a one-line description, whether it is
    given the true parameters."""

    factory: Callable[..., Any]
    description: str = ""
    needs_truth: bool = False


@dataclass
class LoadedController:
    """A built controller with its label (the name or spec it was built from), what reset() is given, and where it
    came from (:func:`source_of`: what a result records of it)."""

    controller: Any
    name: str
    needs_truth: bool
    provenance: dict = field(default_factory=dict)


def source_of(obj: Any, spec: str, options: Mapping[str, Any] | None) -> dict:
    """What a result records of a controller: its ``spec`` (a name, ``file.py:Name``, ``module:Name``, or the label
    of an object), the ``options`` it was built with (None for an object), how it was named (``kind``: bundled,
    registered, file, module, object) and the file of its code with its sha256 (None for a bundled one: the
    package's version and revision say which)."""
    package = __name__.split(".", 1)[0]  # spacerobot_mj
    kind = "object"
    if isinstance(spec, str) and ":" not in spec and spec in REGISTRY:
        kind = "registered"
    elif isinstance(spec, str) and ":" in spec:
        where = spec.rpartition(":")[0]
        kind = "file" if where.endswith(".py") or "/" in where or "\\" in where else "module"
    target = obj if isinstance(obj, type) or callable(obj) and not hasattr(obj, "compute") else type(obj)
    module = getattr(inspect.getmodule(target), "__name__", "") or ""
    if kind == "registered" and (module == package or module.startswith(package + ".")):
        kind = "bundled"
    path: str | None = None
    if kind != "bundled":
        try:
            path = inspect.getsourcefile(target)
        except (TypeError, OSError):
            path = None
    digest = hashlib.sha256(Path(path).read_bytes()).hexdigest() if path and Path(path).is_file() else None
    return {"spec": spec, "kind": kind, "options": None if options is None else dict(options),
            "source": path, "source_sha256": digest}  # fmt: skip


#: name -> entry; the bundled controllers are registered by :mod:`spacerobot_mj.controllers`.
REGISTRY: dict[str, ControllerEntry] = {}


def register_controller(name: str, factory: Callable[..., Any], description: str = "",
                        needs_truth: bool | None = None) -> None:  # fmt: skip
    """Make ``name`` usable wherever a controller is named (``--controller``, ``[control] controller``,
    ``spacerobot_mj.run(controller=...)``). ``factory`` is a class or callable taking the options as keyword
    arguments; ``needs_truth`` defaults to the factory's own ``needs_truth`` attribute (False)."""
    if not isinstance(name, str) or not name or ":" in name:
        raise ControllerError(f"controller name must be a non-empty string without ':', got {name!r}")
    if not callable(factory):
        raise ControllerError(f"controller {name!r}: factory {factory!r} is not callable")
    truth = bool(getattr(factory, "needs_truth", False)) if needs_truth is None else bool(needs_truth)
    REGISTRY[name] = ControllerEntry(factory, description or _first_line(factory), truth)


def _first_line(obj: Any) -> str:
    doc = inspect.getdoc(obj) or ""
    return doc.splitlines()[0] if doc else ""


def _load_file(path_text: str) -> types.ModuleType:
    path = Path(path_text).expanduser()
    if path.is_dir():
        raise ControllerError(f"controller file {path_text}: a directory, not a Python file (file.py:Name)")
    if not path.is_file():
        raise ControllerError(f"controller file {path_text}: not found")
    path = path.resolve()
    # One module per file content and place: a file loaded twice is one module, an edited one is new.
    tag = hashlib.sha256(str(path).encode() + path.read_bytes()).hexdigest()[:12]
    mod_name = f"spacerobot_mj_user_{path.stem}_{tag}"
    if mod_name in sys.modules:
        return sys.modules[mod_name]
    spec = importlib.util.spec_from_file_location(mod_name, path)
    if spec is None or spec.loader is None:
        raise ControllerError(f"controller file {path_text}: cannot be imported as Python")
    module = importlib.util.module_from_spec(spec)
    sys.modules[mod_name] = module  # dataclasses and pickling look the module up by name
    try:
        spec.loader.exec_module(module)
    except BaseException as exc:
        del sys.modules[mod_name]
        if isinstance(exc, KeyboardInterrupt | SystemExit):
            raise
        raise ControllerError(f"controller file {path_text}: import failed: {_one_line(exc)}") from None
    return module


def _load_module(name: str) -> types.ModuleType:
    try:
        return importlib.import_module(name)
    except ModuleNotFoundError as exc:
        if exc.name and name.startswith(exc.name):
            raise ControllerError(f"controller module {name!r}: not found (is it on PYTHONPATH?)") from None
        raise ControllerError(f"controller module {name!r}: import failed: {_one_line(exc)}") from None
    except Exception as exc:
        raise ControllerError(f"controller module {name!r}: import failed: {_one_line(exc)}") from None


def _one_line(exc: BaseException) -> str:
    text = " ".join(str(exc).split())
    return f"{type(exc).__name__}: {text}" if text else type(exc).__name__


def _defined_names(module: types.ModuleType) -> list[str]:
    mod = module.__name__
    return sorted(
        n for n, v in vars(module).items()
        if not n.startswith("_") and callable(v) and getattr(v, "__module__", None) == mod
    )  # fmt: skip


def resolve(spec: str) -> tuple[Callable[..., Any], str, bool]:
    """(factory, label, needs_truth) of a controller name or ``file.py:Name`` / ``package.module:Name``."""
    if not isinstance(spec, str) or not spec.strip():
        raise ControllerError(f"controller must be a name, file.py:Name or module:Name; got {spec!r}")
    spec = spec.strip()
    if ":" not in spec:
        if spec in REGISTRY:
            e = REGISTRY[spec]
            return e.factory, spec, e.needs_truth
        near = difflib.get_close_matches(spec, list(REGISTRY), n=1)
        hint = f" (did you mean {near[0]!r}?)" if near else ""
        raise ControllerError(
            f"unknown controller {spec!r}{hint}; valid: {', '.join(REGISTRY)}, or path/to/file.py:Name, "
            "or package.module:Name"
        )
    where, _, attr = spec.rpartition(":")
    if not where or not attr.isidentifier():
        raise ControllerError(f"controller {spec!r}: expected file.py:Name or package.module:Name")
    is_file = where.endswith(".py") or "/" in where or "\\" in where
    module = _load_file(where) if is_file else _load_module(where)
    if not hasattr(module, attr):
        names = _defined_names(module)
        near = difflib.get_close_matches(attr, names, n=1)
        hint = f" (did you mean {near[0]!r}?)" if near else ""
        raise ControllerError(f"controller {spec!r}: {where} has no {attr!r}{hint}; it defines: "
                              f"{', '.join(names) or '(nothing callable)'}")  # fmt: skip
    factory = getattr(module, attr)
    if not callable(factory):
        raise ControllerError(f"controller {spec!r}: {attr} is not a class or a function")
    return factory, spec, bool(getattr(factory, "needs_truth", False))


def describe(factory: Callable[..., Any]) -> tuple[dict[str, inspect.Parameter], bool]:
    """(keyword parameters by name, whether it takes any other keyword) of a class or factory."""
    try:
        sig = inspect.signature(factory, eval_str=True)
    except (NameError, TypeError, ValueError):
        try:
            sig = inspect.signature(factory)
        except (TypeError, ValueError):
            return {}, True
    params, var_kw = {}, False
    for p in sig.parameters.values():
        if p.kind is p.VAR_KEYWORD:
            var_kw = True
        elif p.kind in (p.POSITIONAL_OR_KEYWORD, p.KEYWORD_ONLY):
            params[p.name] = p
    return params, var_kw


def _type_ok(value: Any, ann: Any) -> bool:
    """Whether a TOML value fits an annotation; annotations it cannot judge accept anything."""
    if ann is inspect.Parameter.empty or ann is Any:
        return True
    origin = typing.get_origin(ann)
    if origin in (typing.Union, types.UnionType):
        return any(_type_ok(value, a) for a in typing.get_args(ann))
    if ann is type(None):
        return value is None
    if ann is bool:
        return isinstance(value, bool)
    if ann is float:
        return isinstance(value, int | float) and not isinstance(value, bool)
    if ann is int:
        return isinstance(value, int) and not isinstance(value, bool)
    if ann is str:
        return isinstance(value, str)
    if origin in (tuple, list) or ann in (tuple, list):
        if not isinstance(value, list | tuple):
            return False
        args = [a for a in typing.get_args(ann) if a is not Ellipsis]
        return all(_type_ok(v, args[0]) for v in value) if len(args) == 1 else True
    if origin is dict or ann is dict:
        return isinstance(value, dict)
    if getattr(ann, "__name__", "") == "ndarray":
        return isinstance(value, list | tuple | int | float) and not isinstance(value, bool)
    return True


def _type_name(ann: Any) -> str:
    if typing.get_args(ann):
        return str(ann).replace("typing.", "")
    return getattr(ann, "__name__", None) or str(ann).replace("typing.", "")


def _shown(p: inspect.Parameter) -> str:
    return p.name if p.default is p.empty or repr(p.default) == "<factory>" else f"{p.name}={p.default!r}"


def check_options(factory: Callable[..., Any], options: Mapping[str, Any], label: str) -> None:
    """Unknown options and values of the wrong type (by the parameters' annotations): one ControllerError."""
    params, var_kw = describe(factory)
    for key, value in options.items():
        if key not in params:
            if var_kw:
                continue
            valid = ", ".join(_shown(p) for p in params.values())
            near = difflib.get_close_matches(key, list(params), n=1)
            hint = f" (did you mean {near[0]!r}?)" if near else ""
            raise ControllerError(f"controller {label}: unknown option {key!r}{hint}; valid: {valid or '(none)'}")
        ann = params[key].annotation
        if not _type_ok(value, ann):
            raise ControllerError(
                f"controller {label}: option {key!r} expects {_type_name(ann)}, got {type(value).__name__} {value!r}"
            )


def load_controller(spec: str, options: Mapping[str, Any] | None = None) -> LoadedController:
    """Build the controller that ``spec`` names with ``options`` (keyword arguments); see the module docstring."""
    factory, label, needs_truth = resolve(spec)
    opts = dict(options or {})
    check_options(factory, opts, label)
    try:
        ctrl = factory(**opts)
    except (KeyboardInterrupt, SystemExit):
        raise
    except Exception as exc:
        raise ControllerError(f"controller {label}: building it failed: {_one_line(exc)}") from None
    check_instance(ctrl, label)
    truth = needs_truth or bool(getattr(ctrl, "needs_truth", False))
    return LoadedController(ctrl, label, truth, source_of(factory, label, opts))


def check_instance(ctrl: Any, label: str) -> None:
    """A controller object must have a callable ``compute``; ``reset`` and ``state``, if present, must be callable."""
    if not callable(getattr(ctrl, "compute", None)):
        raise ControllerError(f"controller {label}: {type(ctrl).__name__} has no compute(obs, ref) method")
    for name in ("reset", "state"):
        if hasattr(ctrl, name) and not callable(getattr(ctrl, name)):
            raise ControllerError(f"controller {label}: {type(ctrl).__name__}.{name} is not callable")
