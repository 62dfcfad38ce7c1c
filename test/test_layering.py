"""The layers: the model, fitting, evaluation and offline I/O code runs without ROS.

The math (``model/``), the fit (``fitting/``), the analyses (``evaluation/``) and the readers and
writers of recordings (``recordings/``) import no rclpy and no message package (``*_msgs``,
``*_interfaces``), directly or through what they import, so they run on a machine without ROS
and are tested without a graph. Two checks:

- every ``import`` statement of their source files, also those inside functions (AST);
- importing each of their modules in a child Python in which rclpy and the message packages
  cannot be imported (what they import, transitively, at import time).

Each check is also run on a module that does import rclpy (``nodes.common``), which it must
refuse: the checks can fail.
"""
from __future__ import annotations

import ast
import json
import subprocess
import sys
from pathlib import Path

import pytest

import emg_ankle_control

PACKAGE = Path(emg_ankle_control.__file__).resolve().parent
#: The ROS-free layers, subpackages of emg_ankle_control.
ROS_FREE = ('model', 'fitting', 'evaluation', 'recordings')
#: A module that imports rclpy: the checks must refuse it.
ROS_MODULE = 'emg_ankle_control.nodes.common'


def is_ros(module: str) -> bool:
    """rclpy, or a ROS message / interface package."""
    top = module.split('.')[0]
    return top == 'rclpy' or top.endswith('_msgs') or top.endswith('_interfaces')


def source_files(layer: str) -> list[Path]:
    files = sorted((PACKAGE / layer).rglob('*.py'))
    assert files, f'no source files in {PACKAGE / layer}'
    return files


def module_name(path: Path) -> str:
    parts = path.relative_to(PACKAGE.parent).with_suffix('').parts
    return '.'.join(parts[:-1] if parts[-1] == '__init__' else parts)


def ros_imports(path: Path) -> list[str]:
    """``file:line module`` of every import of a ROS module in a source file."""
    found = []
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            names = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            names = [node.module]
        else:
            continue
        found += [f'{path.name}:{node.lineno} {name}' for name in names if is_ros(name)]
    return found


# The child: a finder first on sys.meta_path refuses every ROS module, then each module given
# on the command line is imported; prints {module: error or ""} as JSON.
CHILD = '''
import importlib, json, sys

class NoRos:
    def find_spec(self, name, path=None, target=None):
        top = name.split('.')[0]
        if top == 'rclpy' or top.endswith('_msgs') or top.endswith('_interfaces'):
            raise ImportError(f'{name} is ROS')
        return None

sys.meta_path.insert(0, NoRos())
errors = {}
for module in sys.argv[1:]:
    try:
        importlib.import_module(module)
        errors[module] = ''
    except ImportError as error:
        errors[module] = str(error)
print(json.dumps(errors))
'''


def import_without_ros(modules: list[str]) -> dict[str, str]:
    result = subprocess.run([sys.executable, '-c', CHILD, *modules], capture_output=True,
                            text=True, timeout=120, check=True)
    return json.loads(result.stdout)


@pytest.mark.parametrize('layer', ROS_FREE)
def test_no_source_file_imports_ros(layer):
    found = [hit for path in source_files(layer) for hit in ros_imports(path)]
    assert not found, f'{layer}/ imports ROS: {", ".join(found)}'


@pytest.mark.parametrize('layer', ROS_FREE)
def test_every_module_imports_without_ros(layer):
    modules = [module_name(path) for path in source_files(layer)]
    errors = {module: error for module, error in import_without_ros(modules).items() if error}
    assert not errors, f'{layer}/ needs ROS: {errors}'


def test_the_checks_refuse_a_module_that_imports_rclpy():
    path = PACKAGE.joinpath(*ROS_MODULE.split('.')[1:]).with_suffix('.py')
    assert any('rclpy' in hit for hit in ros_imports(path))
    assert 'is ROS' in import_without_ros([ROS_MODULE])[ROS_MODULE]
