"""Where the package's data folders (``config``, ``msg_defs``) are, however the package was installed.

Looked up in this order, first existing folder wins:

1. ``<share>/marine_adaptive_control/<name>`` through the ament index: a colcon install (what ``ros2 run``
   and the launch files use), found from ``AMENT_PREFIX_PATH``.
2. ``marine_adaptive_control/<name>`` inside the installed package (``importlib.resources``): a plain
   ``pip install`` (no colcon, no ament index), where setup.py ships the folders as package data.
3. ``<name>/`` next to the package directory: the source tree (``python -m`` from a checkout).

None of these depends on the working directory.
"""

from __future__ import annotations

from importlib import resources
from pathlib import Path

PACKAGE_NAME = "marine_adaptive_control"
SOURCE_ROOT = Path(__file__).resolve().parents[2]   # the checkout, when running from the source tree


def _share_dir(name: str) -> Path | None:
    try:
        from ament_index_python.packages import get_package_share_directory

        return Path(get_package_share_directory(PACKAGE_NAME)) / name
    except Exception:  # noqa: BLE001 - no ament_index_python, AMENT_PREFIX_PATH unset, package not indexed
        return None


def _package_dir(name: str) -> Path | None:
    try:
        d = resources.files(PACKAGE_NAME).joinpath(name)
    except (ModuleNotFoundError, TypeError):
        return None
    return d if isinstance(d, Path) else None   # a zipped install is not a folder we can hand out


def data_dir(name: str) -> Path:
    """The package's data folder ``name`` (e.g. ``"config"``), see the module docstring for the order.

    Returns the source-tree path when no installed copy exists (it may then not exist either).
    """
    for candidate in (_share_dir(name), _package_dir(name)):
        if candidate is not None and candidate.is_dir():
            return candidate
    return SOURCE_ROOT / name
