"""The data the package ships, found through :mod:`importlib.resources`: the MJCF models, the bundled scenarios
and studies, the Foxglove layouts.

In the repository they stand at its top level (``models/``, ``scenarios/``, ``studies/``, ``foxglove/``) and the
package reaches them through ``spacerobot_mj/data/`` (links); a wheel carries them inside the package, so an
installed package finds them from any folder, on a Dask worker too. Nothing here looks at the working directory.
"""

from __future__ import annotations

import os
from importlib.resources import files
from pathlib import Path

__all__ = ["bundled", "data_dir", "layout_path", "models_dir", "scenario_path", "study_path"]

#: ``SPACEROBOT_MJ_MODELS``: a folder of MJCF models to use instead of the bundled ones (same file names)
MODELS_ENV = "SPACEROBOT_MJ_MODELS"


def data_dir() -> Path:
    """The package's data folder, as a file-system path (MuJoCo's XML loader follows ``<include>`` on disk)."""
    root = files("spacerobot_mj").joinpath("data")
    path = Path(str(root))
    if not path.is_dir():  # a zipped install: the models need real files
        raise RuntimeError(f"spacerobot_mj's data folder is not on the file system ({root}); install it unzipped")
    return path


def models_dir() -> Path:
    """The MJCF models: :data:`MODELS_ENV` if set, else the bundled ``models/``."""
    return Path(os.environ[MODELS_ENV]) if os.environ.get(MODELS_ENV) else data_dir() / "models"


def bundled(kind: str) -> list[str]:
    """The names (file stems) of the bundled ``scenarios`` or ``studies``."""
    return sorted(p.stem for p in (data_dir() / kind).glob("*.toml"))


def scenario_path(name: str) -> Path:
    """The file of a bundled scenario (it may not exist: the caller says so)."""
    return data_dir() / "scenarios" / f"{name}.toml"


def study_path(name: str) -> Path:
    """The file of a bundled study (it may not exist: the caller says so)."""
    return data_dir() / "studies" / f"{name}.toml"


def layout_path(camera: bool = True) -> Path:
    """The Foxglove layout: with the camera panel (``foxglove/layout.json`` of the repository, for runs with
    ``--video``) or without it (``foxglove/layout_no_camera.json``)."""
    return data_dir() / ("foxglove_layout.json" if camera else "foxglove_layout_no_camera.json")
