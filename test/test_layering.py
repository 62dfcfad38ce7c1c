"""The layers: the model, fitting, evaluation, offline I/O and offline tools run without ROS.

The ROS-free code (:data:`ROS_FREE`: ``model/``, ``fitting/``, ``evaluation/``,
``recordings/``, ``synthetic/``, ``names.py``, ``codec.py``, the device layer of ``vsem_driver``
(``device/``), the simulated device's model, the device interface and the modules it imports,
the driver's command gate, the offline benchmarks and the offline CLIs) imports no ROS package,
so it runs on a machine without ROS and is tested without a graph. A module is ROS
(:func:`is_ros`) when its top-level package is an ament package of the ROS install (the resource
index of every ``AMENT_PREFIX_PATH`` prefix: rclpy, the message and service packages, rosidl_*,
rcl*, rmw*, builtin_interfaces, ament_index_python, ...) or has the name of one
(:data:`ROS_PACKAGES`, :data:`ROS_PREFIXES`, :data:`ROS_SUFFIXES`: launch*, rosbag2_py, ... also
where they are not installed). The project's own packages are not judged by name: their imports
are followed.

Two checks:

- the source: every ``import`` statement of each module, also those inside functions (AST),
  followed through the project's own modules (``emg_ankle_control.*``, ``vsem_driver.*``,
  ``bench.*``) to whatever they import, in turn anywhere in their source; any ROS module reached
  fails, with the chain of ``file:line`` that reaches it. The three modules shared by both sides
  whose functions import ROS on demand for the ROS side (QoS profiles, the ament index) are
  listed in :data:`ON_DEMAND` with the reason; the imports inside their functions do not count;
- importing each module in a child Python in which no ROS module can be imported (what they
  import, transitively, at import time).

The subpackages of ``vsem_driver`` are layered (:data:`DRIVER_LAYERS`): ``ros/`` (the plumbing)
imports nothing of the others; ``device/`` of the plumbing only its ROS-free interface modules;
``sim/`` (the simulated device) and ``node/`` (the driver's node) nothing of each other. Every
module of ``vsem_driver`` is in one of them.

Each check is also run on a module that imports rclpy (``nodes.common``) and on an import inside
a function of a temporary module, which they must refuse: the checks can fail.

No import cycle (:func:`import_cycles`): no module of :data:`PROJECT` imports, at its top or in a
function, one that imports it back, directly or through others; a failure names each cycle with
the ``file:line`` of its imports. Nothing under src/ imports ``bench``. The cycle check is also
run on a temporary package with a cycle closed inside a function.

One import path per name (:data:`ONE_HOME`): nothing under src/, bench/ or test/ imports a name
through the controller's names or codec module, or the device interface, that the module only
imports itself (the device's names come from ``vsem_driver.ros.interface``, the stamp
conversions from ``vsem_driver.ros.stamps``); also run on a temporary module that does, which it
must refuse.
"""
from __future__ import annotations

import ast
import functools
import json
import os
import sys
from pathlib import Path

import pytest

import bench
import emg_ankle_control
import vsem_driver
from emg_ankle_control import processes

#: The project's Python packages (those of src/ and the checkout's benchmarks, ``bench/``):
#: followed through their source, not judged by name.
PROJECT = {'emg_ankle_control': Path(emg_ankle_control.__file__).resolve().parent,
           'vsem_driver': Path(vsem_driver.__file__).resolve().parent,
           'bench': Path(bench.__file__).resolve().parent}
#: ROS Python packages that need not be installed here (judged by name as well as by the index).
ROS_PACKAGES = frozenset({'rclpy', 'rosbag2_py', 'ros2cli', 'ros2launch', 'message_filters',
                          'launch', 'launch_ros', 'launch_testing', 'launch_testing_ros',
                          'ament_index_python', 'builtin_interfaces', 'std_srvs', 'rpyutils',
                          'tf2_ros', 'tf2_py', 'rosgraph_msgs', 'domain_coordinator',
                          'tracetools', 'rosidl_runtime_py'})
ROS_PREFIXES = ('rcl', 'rmw', 'rosidl', 'rosbag2', 'ament_', 'launch', 'ros2', 'tf2')
ROS_SUFFIXES = ('_msgs', '_srvs', '_interfaces', '_actions')

#: The ROS-free modules: packages (every module below them) and single modules.
ROS_FREE = ('emg_ankle_control.model', 'emg_ankle_control.fitting',
            'emg_ankle_control.evaluation', 'emg_ankle_control.recordings',
            'emg_ankle_control.synthetic', 'emg_ankle_control.names', 'emg_ankle_control.codec',
            'vsem_driver.device', 'vsem_driver.sim.mechanics', 'vsem_driver.sim.firmware',
            'vsem_driver.ros.interface', 'vsem_driver.ros.stamps', 'vsem_driver.ros.command_auth',
            'vsem_driver.ros.parameter_fields', 'vsem_driver.node.command_gate',
            'emg_ankle_control.profiles',
            'bench.figures', 'bench.model', 'bench.fit', 'bench.oversleep',
            'emg_ankle_control.cli.common', 'emg_ankle_control.cli.calibrate',
            'emg_ankle_control.cli.evaluate', 'emg_ankle_control.cli.fit',
            'emg_ankle_control.cli.make_bags', 'emg_ankle_control.cli.predict')
#: The CLIs that are ROS processes or start them, and why: every CLI is in one of the two lists.
ROS_CLIS = {
    'bag_play': 'a ROS node: plays a bag onto the graph\'s topics',
    'bag_record': 'a ROS node: records the graph\'s topics to a bag',
    'bag_runtime': 'the rclpy side of bag_play / bag_record (QoS, message classes)',
    'closed_loop': 'runs closed_loop_graph\'s trials',
    'closed_loop_graph': 'starts the graph (scripts/start_graph.sh) and enables the driver '
                         'through its service',
    'closed_loop_report': 'the report of closed_loop_graph\'s trial runs (TrialRun)',
    'wait_for_nodes': 'an rclpy participant that waits for the graph\'s nodes and brings a '
                      'lifecycle node up',
    'observers': 'the entry points of bag_record and console: imports them once its priority '
                 'is lowered',
    'graph_check': 'reads the nodes\' declared parameters from their modules (rclpy nodes) '
                   'and opens the device\'s CAN bus',
}
#: The modules shared by both sides whose functions may import ROS on demand, for the ROS side
#: (their module body imports none: the child check): module -> what for.
ON_DEMAND = {
    'vsem_driver.ros.interface': 'the rclpy QoS profile of a stream',
    'vsem_driver.ros.stamps': 'the message class of a stamp',
    'emg_ankle_control.names': 'the rclpy QoS profile of a monitor',
    'emg_ankle_control.resources': 'the installed share directory through the ament index; '
                                   'without ROS, $EMG_ANKLE_ROOT (else a ResourceError says so)',
}
#: The subpackages of vsem_driver and what each may import of vsem_driver besides itself (module
#: prefixes): the ROS plumbing below everything, the device on the plumbing's ROS-free interface
#: modules, the simulated device and the driver's node on both, never on each other.
DRIVER_LAYERS = {
    'vsem_driver.ros': (),
    'vsem_driver.device': ('vsem_driver.ros.interface', 'vsem_driver.ros.parameter_fields'),
    'vsem_driver.sim': ('vsem_driver.ros', 'vsem_driver.device'),
    'vsem_driver.node': ('vsem_driver.ros', 'vsem_driver.device'),
}
#: A module that imports rclpy: the checks must refuse it.
ROS_MODULE = 'emg_ankle_control.nodes.common'


@functools.lru_cache(maxsize=None)
def ament_packages() -> frozenset[str]:
    """The packages of the ament resource index of every ``AMENT_PREFIX_PATH`` prefix."""
    names = set()
    for prefix in filter(None, os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep)):
        index = Path(prefix) / 'share' / 'ament_index' / 'resource_index' / 'packages'
        if index.is_dir():
            names.update(path.name for path in index.iterdir())
    return frozenset(names)


def is_ros(module: str) -> bool:
    """A module of a ROS package (module docstring); never one of :data:`PROJECT`."""
    top = module.split('.')[0]
    if top in PROJECT:
        return False
    return (top in ament_packages() or top in ROS_PACKAGES or top.startswith(ROS_PREFIXES)
            or top.endswith(ROS_SUFFIXES))


def module_file(module: str) -> Path | None:
    """The source file of a project module, or None (not a project module, or a name that is an
    attribute rather than a module)."""
    top, *rest = module.split('.')
    if top not in PROJECT:
        return None
    base = PROJECT[top].joinpath(*rest)
    for path in (base.with_suffix('.py'), base / '__init__.py'):
        if path.is_file():
            return path
    return None


def module_name(path: Path) -> str:
    """The dotted name of a project source file (the stem for a file outside the project)."""
    path = path.resolve()
    for top, root in PROJECT.items():
        if path.is_relative_to(root):
            parts = (top, *path.relative_to(root).with_suffix('').parts)
            return '.'.join(parts[:-1] if parts[-1] == '__init__' else parts)
    return path.stem


def modules_of(name: str) -> list[str]:
    """``name`` and, for a package, every module below it."""
    path = module_file(name)
    assert path is not None, f'{name} is not a module of the project'
    if path.name != '__init__.py':
        return [name]
    return sorted(module_name(file) for file in path.parent.rglob('*.py'))


class _Imports(ast.NodeVisitor):
    """(line, function qualname or '', imported module) of every import of a source file; an
    ``from X import name`` also gives ``X.name`` (a submodule, when it is one)."""

    def __init__(self, module: str, is_package: bool) -> None:
        self.package = module if is_package else module.rpartition('.')[0]
        self.scope: list[str] = []
        self.found: list[tuple[int, str, str]] = []

    def _scoped(self, node) -> None:
        self.scope.append(node.name)
        self.generic_visit(node)
        self.scope.pop()

    visit_FunctionDef = visit_AsyncFunctionDef = visit_ClassDef = _scoped

    def _add(self, node, name: str) -> None:
        self.found.append((node.lineno, '.'.join(self.scope), name))

    def visit_Import(self, node: ast.Import) -> None:
        for alias in node.names:
            self._add(node, alias.name)

    def visit_ImportFrom(self, node: ast.ImportFrom) -> None:
        if node.level:
            parts = self.package.split('.')
            base = '.'.join(parts[:len(parts) - node.level + 1])
            source = f'{base}.{node.module}' if node.module else base
        else:
            source = node.module
        self._add(node, source)
        for alias in node.names:
            if alias.name != '*':
                self._add(node, f'{source}.{alias.name}')


def imports(path: Path) -> list[tuple[int, str, str]]:
    module = module_name(path)
    visitor = _Imports(module, path.name == '__init__.py')
    visitor.visit(ast.parse(path.read_text(), str(path)))
    return visitor.found


def ros_reached(path: Path) -> list[str]:
    """Every ROS module the source file ``path`` reaches through its imports and the project
    modules they name, anywhere in their source: one ``file:line -> ... ROS module`` chain each
    (first found). The ROS imports inside the functions of :data:`ON_DEMAND` do not count."""
    found, seen = [], set()

    def visit(file: Path, chain: str) -> None:
        if file in seen:
            return
        seen.add(file)
        module = module_name(file)
        for line, function, imported in imports(file):
            where = f'{chain}{file.name}:{line} {imported}'
            if is_ros(imported):
                if function and module in ON_DEMAND:
                    continue
                found.append(where)
                continue
            # `import a.b.c` runs a, a.b and a.b.c
            parts = imported.split('.')
            for end in range(1, len(parts) + 1):
                target = module_file('.'.join(parts[:end]))
                if target is not None:
                    visit(target, f'{where} -> ')

    visit(path.resolve(), '')
    return found


# The child: a finder first on sys.meta_path refuses every ROS module (the rule of this file,
# loaded from it), then each module given on the command line is imported; prints
# {module: error or ""} as JSON.
CHILD = '''
import importlib, importlib.util, json, sys

spec = importlib.util.spec_from_file_location('layering_rule', sys.argv[1])
rule = importlib.util.module_from_spec(spec)
spec.loader.exec_module(rule)

class NoRos:
    def find_spec(self, name, path=None, target=None):
        if rule.is_ros(name):
            raise ImportError(f'{name} is ROS')
        return None

sys.meta_path.insert(0, NoRos())
errors = {}
for module in sys.argv[2:]:
    try:
        importlib.import_module(module)
        errors[module] = ''
    except ImportError as error:
        errors[module] = str(error)
print(json.dumps(errors))
'''


def import_without_ros(modules: list[str]) -> dict[str, str]:
    # runs to completion, from the checkout's root, where ``bench`` is
    result = processes.run([sys.executable, '-c', CHILD, __file__, *modules],
                           cwd=PROJECT['bench'].parent, capture_output=True, text=True,
                           timeout=240, check=True)
    return json.loads(result.stdout)


@pytest.mark.parametrize('layer', ROS_FREE)
def test_no_source_reaches_ros(layer):
    found = [hit for module in modules_of(layer) for hit in ros_reached(module_file(module))]
    assert not found, f'{layer} reaches ROS: ' + '; '.join(found)


@functools.lru_cache(maxsize=None)
def ros_free_import_errors() -> dict[str, str]:
    """:func:`import_without_ros` of every module of :data:`ROS_FREE`, in one child."""
    return import_without_ros(sorted({module for layer in ROS_FREE
                                      for module in modules_of(layer)}))


@pytest.mark.parametrize('layer', ROS_FREE)
def test_every_module_imports_without_ros(layer, child_processes):
    errors = {module: ros_free_import_errors()[module] for module in modules_of(layer)
              if ros_free_import_errors()[module]}
    assert not errors, f'{layer} needs ROS: {errors}'


def test_every_cli_is_ros_free_or_says_why_not():
    clis = {module.rpartition('.')[2] for module in modules_of('emg_ankle_control.cli')} - {'cli'}
    ros_free = {layer.rpartition('.')[2] for layer in ROS_FREE
                if layer.startswith('emg_ankle_control.cli.')}
    assert not ros_free & set(ROS_CLIS)
    assert clis == ros_free | set(ROS_CLIS), clis ^ (ros_free | set(ROS_CLIS))
    # the ones said to need ROS do reach it (else they belong to ROS_FREE)
    for cli in ROS_CLIS:
        assert ros_reached(module_file(f'emg_ankle_control.cli.{cli}')), cli


def test_every_on_demand_module_imports_ros_in_a_function():
    """No stale allowance: each module of ON_DEMAND does import ROS on demand."""
    for module in ON_DEMAND:
        assert any(function and is_ros(imported)
                   for _, function, imported in imports(module_file(module))), \
            f'{module} imports no ROS in a function: drop it from ON_DEMAND'


def test_the_rule_names_the_ros_packages():
    for name in ('rclpy.node', 'std_msgs.msg', 'std_srvs.srv', 'emg_ankle_msgs.msg',
                 'builtin_interfaces.msg', 'rosidl_runtime_py', 'rosbag2_py',
                 'ament_index_python.packages', 'launch', 'launch_ros.actions', 'rcl_interfaces',
                 'rmw_implementation', 'sensor_msgs', 'diagnostic_msgs.msg'):
        assert is_ros(name), name
    for name in ('numpy', 'scipy.optimize', 'yaml', 'can', 'rosbags.rosbag2', 'psutil',
                 'emg_ankle_control.nodes.common', 'vsem_driver.ros.runtime'):
        assert not is_ros(name), name


def test_the_checks_refuse_a_module_that_imports_rclpy(child_processes):
    assert any(hit.endswith(' rclpy') or ' rclpy.' in hit
               for hit in ros_reached(module_file(ROS_MODULE)))
    assert 'is ROS' in import_without_ros([ROS_MODULE])[ROS_MODULE]


def test_the_source_check_refuses_an_import_inside_a_function(tmp_path):
    """A function that imports a project module importing rclpy, and one importing a service
    package, each in a module whose body imports nothing of ROS."""
    probe = tmp_path / 'layering_probe.py'
    probe.write_text('import math\n\n\ndef spin():\n'
                     f'    from {ROS_MODULE.rpartition(".")[0]} import common\n\n\n'
                     'class Service:\n    def call(self):\n        import std_srvs.srv\n')
    found = ros_reached(probe)
    assert any(hit.startswith('layering_probe.py:5 ') and 'common.py:' in hit
               and ' rclpy' in hit for hit in found), found
    assert any(hit == 'layering_probe.py:10 std_srvs.srv' for hit in found), found


# -- import cycles: no two modules of the project import each other, directly or through others --
class _ModuleImports(_Imports):
    """:class:`_Imports` where ``from X import a`` gives ``X.a`` alone when ``a`` is a module of
    the project, ``X`` when it is a name of ``X``."""

    def visit_ImportFrom(self, node: ast.ImportFrom) -> None:
        start = len(self.found)
        super().visit_ImportFrom(node)
        source, *names = self.found[start:]
        submodules = [found for found in names if module_file(found[2]) is not None]
        self.found[start:] = submodules + ([source] if len(submodules) < len(node.names) else [])


def import_graph(packages) -> dict[str, dict[str, str]]:
    """Module of ``packages`` -> {project module it imports: ``file:line`` of the first import}:
    every import, also inside functions. An import counts for the module it names, not for the
    packages above it (which Python runs first): a package's ``__init__`` that imports its own
    modules makes no cycle with them."""
    graph: dict[str, dict[str, str]] = {}
    for top in packages:
        for path in sorted(PROJECT[top].rglob('*.py')):
            module = module_name(path)
            visitor = _ModuleImports(module, path.name == '__init__.py')
            visitor.visit(ast.parse(path.read_text(), str(path)))
            edges = graph.setdefault(module, {})
            for line, _, imported in visitor.found:
                target = module_file(imported)
                if target is not None and module_name(target) != module:
                    edges.setdefault(module_name(target), f'{path.name}:{line}')
    return graph


def import_cycles(packages) -> list[str]:
    """One line per group of modules of ``packages`` that import each other (a strongly connected
    component of :func:`import_graph`, Tarjan's algorithm): its shortest cycle through the first
    module, ``a (a.py:3) -> b (b.py:9) -> a``, and the group's modules when it has more."""
    graph = import_graph(packages)
    order: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    groups: list[list[str]] = []

    def connect(module: str) -> None:
        order[module] = low[module] = len(order)
        stack.append(module)
        for target in graph.get(module, {}):
            if target not in order:
                connect(target)
                low[module] = min(low[module], low[target])
            elif target in stack:
                low[module] = min(low[module], order[target])
        if low[module] == order[module]:
            group = []
            while not group or group[-1] != module:
                group.append(stack.pop())
            if len(group) > 1:
                groups.append(sorted(group))

    for module in sorted(graph):
        if module not in order:
            connect(module)
    found = []
    for group in sorted(groups):
        start, members = group[0], set(group)
        paths = {start: [start]}
        queue = [start]
        while queue:    # breadth first, so the first way back to start is a shortest one
            module = queue.pop(0)
            targets = [t for t in graph.get(module, {}) if t in members]
            if start in targets:
                cycle = paths[module] + [start]
                break
            for target in targets:
                if target not in paths:
                    paths[target] = paths[module] + [target]
                    queue.append(target)
        steps = ' -> '.join(f'{a} ({graph[a][b]})' for a, b in zip(cycle, cycle[1:]))
        found.append(f'{steps} -> {start}' + (f' [the group: {", ".join(group)}]'
                                               if len(group) > len(cycle) - 1 else ''))
    return found


@pytest.mark.parametrize('package', sorted(PROJECT))
def test_no_import_cycle(package):
    """No module imports, at its top or in a function, a module that imports it back, directly
    or through others (the import graph of every package of :data:`PROJECT`: a cycle may cross
    packages)."""
    cycles = [cycle for cycle in import_cycles(PROJECT) if f'{package}.' in cycle]
    assert not cycles, f'import cycles through {package}: ' + '; '.join(cycles)


def test_the_cycle_check_finds_a_cycle_through_a_function(tmp_path, monkeypatch):
    """A cycle closed by an import inside a function is found, with its lines; a package's
    ``__init__`` importing its modules, and a module importing its siblings as ``from . import``,
    are none."""
    package = tmp_path / 'cycle_probe'
    package.mkdir()
    (package / '__init__.py').write_text('from .a import A\nfrom .c import C\n')
    (package / 'a.py').write_text('from .b import helper\n\nA = 1\n')
    (package / 'b.py').write_text('import math\n\n\ndef helper():\n    from .a import A\n'
                                  '    return math.floor(A)\n')
    (package / 'c.py').write_text('from . import a, b\n\nC = a.A + b.helper()\n')
    monkeypatch.setitem(PROJECT, 'cycle_probe', package)
    assert import_cycles(['cycle_probe']) == [
        'cycle_probe.a (a.py:1) -> cycle_probe.b (b.py:5) -> cycle_probe.a']
    # a group of three whose shortest cycle through its first module has two
    (package / 'c.py').write_text('from . import b\n\nC = 3\n')
    (package / 'b.py').write_text('from .c import C\n\n\ndef helper():\n'
                                  '    from .a import A\n    return A + C\n')
    assert import_cycles(['cycle_probe']) == [
        'cycle_probe.a (a.py:1) -> cycle_probe.b (b.py:5) -> cycle_probe.a '
        '[the group: cycle_probe.a, cycle_probe.b, cycle_probe.c]']


def test_no_package_imports_the_benchmarks():
    """``bench/`` is a tool beside the packages: no module of src/ imports it."""
    found = [f'{path.name}:{line} {imported}' for top in PROJECT if top != 'bench'
             for path in sorted(PROJECT[top].rglob('*.py'))
             for line, _, imported in imports(path) if imported.split('.')[0] == 'bench']
    assert not found, found


#: The modules of shared names: the controller's (topics, nodes, types, QoS), its message codec
#: and the device interface. Each name has one import path, so every name imported from them is
#: one they define: the device's names the controller's modules use are imported from
#: ``vsem_driver.ros.interface``, never through them, and the stamp conversions and command
#: signing from ``vsem_driver.ros.stamps`` and ``vsem_driver.ros.command_auth``, never through
#: the interface.
ONE_HOME = ('emg_ankle_control.names', 'emg_ankle_control.codec', 'vsem_driver.ros.interface')
#: The checkout's tests, beside the modules of :data:`PROJECT`.
TESTS = Path(__file__).resolve().parent


def defined_names(path: Path) -> set[str]:
    """The names a module's body defines: assignments, functions, classes (not imports)."""
    found = set()
    for node in ast.parse(path.read_text(), str(path)).body:
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
            found.add(node.name)
        elif isinstance(node, (ast.Assign, ast.AnnAssign)):
            targets = node.targets if isinstance(node, ast.Assign) else [node.target]
            found.update(target.id for target in targets if isinstance(target, ast.Name))
    return found


def borrowed_names(path: Path, homes=ONE_HOME) -> list[str]:
    """``file:line module.name`` of each name the source file ``path`` takes from a module of
    ``homes`` that the module does not define itself (it imports it): ``from M import name``,
    or ``M.name`` after ``from package import M`` or ``import ... as``."""
    module = module_name(path)
    package = module if path.name == '__init__.py' else module.rpartition('.')[0]
    tree = ast.parse(path.read_text(), str(path))
    taken, aliases = [], {}
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom):
            source = node.module or ''
            if node.level:
                parts = package.split('.')
                base = '.'.join(parts[:len(parts) - node.level + 1])
                source = f'{base}.{source}' if node.module else base
            for alias in node.names:
                if source in homes:
                    taken.append((node.lineno, source, alias.name))
                elif f'{source}.{alias.name}' in homes:
                    aliases[alias.asname or alias.name] = f'{source}.{alias.name}'
        elif isinstance(node, ast.Import):
            aliases.update({alias.asname: alias.name for alias in node.names
                            if alias.asname and alias.name in homes})
    taken += [(node.lineno, aliases[node.value.id], node.attr) for node in ast.walk(tree)
              if isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name)
              and node.value.id in aliases]
    return [f'{path.name}:{line} {home}.{name}' for line, home, name in taken
            if name not in defined_names(module_file(home))]


def test_a_shared_name_has_one_import_path():
    """Nothing under src/, bench/ or test/ imports a name through :data:`ONE_HOME` that those
    modules only import (a device name of ``vsem_driver.ros.interface``, the names in the
    codec)."""
    files = sorted({*(path for root in PROJECT.values() for path in root.rglob('*.py')),
                    *TESTS.rglob('*.py')})
    found = [hit for path in files for hit in borrowed_names(path)]
    assert not found, found


def test_the_one_path_check_refuses_a_name_taken_through_another_module(tmp_path):
    """A device name through the names module, a name of the names module through the codec,
    in both forms: refused; the names each defines: accepted."""
    probe = tmp_path / 'one_path_probe.py'
    probe.write_text('from emg_ankle_control import codec as messages\n'
                     'from emg_ankle_control.names import DRIVER_NODE, TOPIC_RAW_EMG\n\n'
                     'CHANNELS = messages.EMG_CHANNELS, messages.emg_samples\n')
    assert borrowed_names(probe) == ['one_path_probe.py:2 emg_ankle_control.names.DRIVER_NODE',
                                     'one_path_probe.py:4 emg_ankle_control.codec.EMG_CHANNELS']


def layer_violations(path: Path, layer: str) -> list[str]:
    """The imports of ``vsem_driver`` modules, anywhere in the source file ``path``, that the
    layer ``layer`` of :data:`DRIVER_LAYERS` may not make: ``file:line module`` each."""
    allowed = (layer, *DRIVER_LAYERS[layer])
    return [f'{path.name}:{line} {imported}' for line, _, imported in imports(path)
            if imported.split('.')[0] == 'vsem_driver' and imported != 'vsem_driver'
            and module_file(imported) is not None
            and not any(imported == prefix or imported.startswith(prefix + '.')
                        for prefix in allowed)]


@pytest.mark.parametrize('layer', DRIVER_LAYERS)
def test_the_driver_subpackages_import_only_their_layers(layer):
    found = [hit for module in modules_of(layer)
             for hit in layer_violations(module_file(module), layer)]
    assert not found, f'{layer} imports above its layer: ' + '; '.join(found)


def test_every_driver_module_is_in_a_layer():
    outside = [module for module in modules_of('vsem_driver')
               if module != 'vsem_driver'
               and not any(module.startswith(layer + '.') or module == layer
                           for layer in DRIVER_LAYERS)]
    assert not outside, outside


def test_the_layer_check_refuses_an_import_across_layers(tmp_path):
    """A simulated-device module that imports the driver's node, and a device module that
    imports the executor: both refused."""
    probe = tmp_path / 'layering_probe.py'
    probe.write_text('import math\n\n\ndef start():\n'
                     '    from vsem_driver.node import driver_node\n'
                     '    from vsem_driver.ros.runtime import run_node\n')
    assert layer_violations(probe, 'vsem_driver.sim') == [
        'layering_probe.py:5 vsem_driver.node', 'layering_probe.py:5 vsem_driver.node.driver_node']
    assert layer_violations(probe, 'vsem_driver.device') == [
        'layering_probe.py:5 vsem_driver.node', 'layering_probe.py:5 vsem_driver.node.driver_node',
        'layering_probe.py:6 vsem_driver.ros.runtime']
