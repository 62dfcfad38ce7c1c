"""Where the project's files are, for the tools wherever they run from: one place.

- ``config/``, ``bags/``, ``data/``: under ``$EMG_ANKLE_ROOT`` (an emg-ankle checkout; set by
  ``scripts/env.sh``) when it is set, else in the package's installed share directory
  (``get_package_share_directory('emg_ankle_control')``; ``setup.py`` installs the checkout's
  ``config/*``, ``bags/**`` and ``data/**`` there, as symlinks with ``colcon build
  --symlink-install``).
- the ``emg_ankle_msgs`` ``.msg`` files: the built interface package's share directory, else the
  checkout's ``src/emg_ankle_msgs/msg`` (reading bags needs no ROS install).
- the workspace that runs the graph (``scripts/start_graph.sh`` and ``install/``, for
  ``closed_loop`` and the live benchmark): ``$EMG_ANKLE_ROOT``, else the colcon workspace whose
  ``install/`` holds this package.

What cannot be found raises :class:`ResourceError`: one line naming what is missing and how to
supply it.
"""
from __future__ import annotations

import os
from pathlib import Path

PACKAGE = 'emg_ankle_control'
MESSAGES_PACKAGE = 'emg_ankle_msgs'
ROOT_ENV = 'EMG_ANKLE_ROOT'
START_GRAPH = Path('scripts') / 'start_graph.sh'
#: The line start_graph.sh prints once every node of the graph is up
GRAPH_UP = 'start_graph.sh: graph up'
#: The real treadmill walking trial (OpenSim files, its SOURCE.md and LICENSE), in data_dir().
REAL_WALKING_TRIAL = 'ceinms-rt-subject06-walk36'
_HOW = (f'set {ROOT_ENV} to the emg-ankle checkout (source scripts/env.sh) or source the '
        'workspace\'s install/setup.bash')


class ResourceError(ValueError):
    """A project file or directory that is not where it is looked for (one line: what, where,
    how to supply it)."""


def explicit_root() -> Path | None:
    """``$EMG_ANKLE_ROOT`` as a path, or None when it is unset or empty."""
    value = os.environ.get(ROOT_ENV)
    return Path(value) if value else None


def _installed(package: str, kind: str) -> Path:
    """The installed ``kind`` ('share' or 'prefix') directory of ``package`` (ament index)."""
    try:
        from ament_index_python.packages import (PackageNotFoundError, get_package_prefix,
                                                 get_package_share_directory)
    except ImportError:
        raise ResourceError(f'{ROOT_ENV} is not set and ament_index_python is not importable, so '
                            f'the installed {package} cannot be found: {_HOW}') from None
    lookup = get_package_share_directory if kind == 'share' else get_package_prefix
    try:
        return Path(lookup(package))
    except (PackageNotFoundError, OSError):   # OSError: AMENT_PREFIX_PATH unset
        raise ResourceError(f'{ROOT_ENV} is not set and {package} is not on AMENT_PREFIX_PATH '
                            f'({os.environ.get("AMENT_PREFIX_PATH", "unset")}): '
                            f'{_HOW}') from None


def share_dir() -> Path:
    """The directory holding ``config/``, ``bags/`` and ``data/``: ``$EMG_ANKLE_ROOT``, else the
    package's installed share directory."""
    return explicit_root() or _installed(PACKAGE, 'share')


def _subdirectory(name: str) -> Path:
    base = share_dir()
    path = base / name
    if not path.is_dir():
        where = (f'{ROOT_ENV}={base}' if explicit_root() else
                 f'the installed share directory of {PACKAGE}, {base}')
        remedy = ('point it at the emg-ankle checkout' if explicit_root() else
                  f'rebuild the workspace (scripts/setup.sh or colcon build) or {_HOW}')
        raise ResourceError(f'{name}/ is missing in {where}: {remedy}')
    return path


def config_dir() -> Path:
    """``config/``: parameter files and settings of the nodes and tools."""
    return _subdirectory('config')


def bags_dir() -> Path:
    """``bags/``: the bundled rosbag2 bags (bags/README.md)."""
    return _subdirectory('bags')


def data_dir() -> Path:
    """``data/``: the real recordings the bags are made from (their SOURCE.md and LICENSE)."""
    return _subdirectory('data')


def messages_dir() -> Path:
    """Directory of the ``emg_ankle_msgs`` ``.msg`` files: the installed interface package's
    ``msg/`` (with rosidl's ``.json`` type descriptions), else ``src/emg_ankle_msgs/msg`` of
    ``$EMG_ANKLE_ROOT``."""
    root = explicit_root()
    try:
        return _installed(MESSAGES_PACKAGE, 'share') / 'msg'
    except ResourceError:
        if root is None:
            raise
    return root / 'src' / MESSAGES_PACKAGE / 'msg'


def workspace_dir() -> Path:
    """The emg-ankle workspace that runs the graph (``scripts/start_graph.sh``, ``install/``):
    ``$EMG_ANKLE_ROOT``, else the colcon workspace of this package's install prefix
    (``<workspace>/install/emg_ankle_control``, colcon's default layout)."""
    root = explicit_root()
    workspace = root or _installed(PACKAGE, 'prefix').parent.parent
    if not (workspace / START_GRAPH).is_file():
        where = f'{ROOT_ENV}={workspace}' if root else f'{workspace} (the workspace of the install)'
        raise ResourceError(f'{START_GRAPH} is missing in {where}: set {ROOT_ENV} to the '
                            'emg-ankle checkout that was built (source scripts/env.sh)')
    return workspace


def start_graph_script() -> Path:
    """``scripts/start_graph.sh`` of :func:`workspace_dir`."""
    return workspace_dir() / START_GRAPH


def executable(name: str, package: str = PACKAGE) -> Path:
    """The installed console script ``name`` of ``package`` in :func:`workspace_dir`
    (``install/PACKAGE/lib/PACKAGE/NAME``, what ``ros2 run`` runs)."""
    path = workspace_dir() / 'install' / package / 'lib' / package / name
    if not path.is_file():
        raise ResourceError(f'{path} is not installed: run scripts/setup.sh (or colcon build)')
    return path
