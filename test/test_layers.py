"""The layers point one way, file by file.

Between the packages: analysis/core -> plant model -> nodes -> experiments, with no
import cycle between the three packages, and every package that a package's code
imports declared in its package.xml. Inside them, the import graph of MODULES (every
``import`` / ``from ... import`` in the packages' source, imports written inside
functions included, relative imports resolved against the importing module; the
packages' own tests excluded) has

* no circle between files;
* no import from a lower layer into a higher one (see ``LAYERS``);
* no ROS import (rclpy, message/service/interface packages, launch) in the ROS-free
  layers;

and an import written inside a function says on its line or the line above why it is
there (it keeps an optional, heavy or ROS-side dependency from loading with the module).

Static: the source is read with ``ast``; nothing is imported.
"""

from __future__ import annotations

import ast
import functools
import json
import os
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ('sea_vsic_ros', 'sea_plant_sim', 'sea_experiments')

#: sea_vsic_ros's layers, lowest first: a module may import its own layer and the ones
#: below it, never one above. ``base`` is the model, its schema, its params files, the
#: start-up errors and the number formatting (``BASE``); ``runtime`` the ROS-free loop machinery (the cycle,
#: the plant-side supervisor, the real-time loop, loop statistics); ``ethercat`` the
#: ROS-free fieldbus bridge; ``nodes`` the rclpy shells; ``top`` what starts processes.
#: the modules of the ``base`` layer (sea_vsic_ros/<name>.py)
BASE = ('config', 'param_schema', 'params_yaml', 'startup', 'formatting')
LAYERS = {
    'base': 0, 'core': 1, 'analysis': 1, 'runtime': 2, 'ethercat': 3, 'nodes': 4, 'top': 5,
}
#: the layers that must import nothing of ROS
ROS_FREE = ('base', 'core', 'analysis', 'runtime', 'ethercat')
#: top-level names that are ROS
ROS_NAMES = ('rclpy', 'rcl_interfaces', 'rosgraph_msgs', 'builtin_interfaces', 'launch',
             'launch_ros', 'ament_index_python', 'rosbag2_py', 'rosidl_runtime_py',
             'message_filters', 'tf2_ros')
ROS_SUFFIXES = ('_msgs', '_srvs', '_interfaces')

#: Edges that break the rules and are known (none now). Each is named exactly; any edge
#: not listed fails, and a listed edge that no longer exists fails too, so the list only
#: shrinks.
ALLOWED_CIRCLE_EDGES: set[tuple[str, str]] = set()
#: no import runs from a lower layer into a higher one
ALLOWED_UPWARD_EDGES: set[tuple[str, str]] = set()
#: imports inside functions that do not say why, per module (none now); the counts may
#: only go down
UNEXPLAINED_FUNCTION_IMPORTS: dict[str, int] = {}


def _modules(pkg: str):
    base = ROOT / 'src' / pkg / pkg
    for path in sorted(base.rglob('*.py')):
        name = '.'.join(path.relative_to(base.parent).with_suffix('').parts)
        yield name.removesuffix('.__init__'), path


def all_modules() -> dict[str, Path]:
    return {m: p for pkg in PACKAGES for m, p in _modules(pkg)}


def _resolve(module: str, is_package: bool, node: ast.ImportFrom) -> str:
    """The absolute module a ``from X import ...`` names (``X`` resolved if relative)."""
    if not node.level:
        return node.module or ''
    parts = module.split('.') if is_package else module.split('.')[:-1]
    if node.level - 1 > len(parts) - 1:
        raise ValueError(f'{module}: relative import beyond the top package')
    base = parts[:len(parts) - (node.level - 1)]
    return '.'.join(base + ([node.module] if node.module else []))


@functools.lru_cache(maxsize=None)
def _source(path: Path) -> tuple[str, ast.Module]:
    text = path.read_text()
    return text, ast.parse(text, str(path))


def imports(module: str, path: Path, modules) -> list[tuple[str, int, bool]]:
    """(imported name, line, inside a function) for every import of ``module``. A
    ``from P import n`` where ``P.n`` is a module names ``P.n`` (the file it loads)."""
    tree = _source(path)[1]
    is_package = path.name == '__init__.py'
    out = []

    def walk(node, in_function):
        for child in ast.iter_child_nodes(node):
            inner = in_function or isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef,
                                                      ast.Lambda))
            if isinstance(child, ast.Import):
                out.extend((a.name, child.lineno, in_function) for a in child.names)
            elif isinstance(child, ast.ImportFrom):
                target = _resolve(module, is_package, child)
                for a in child.names:
                    sub = f'{target}.{a.name}'
                    out.append((sub if sub in modules else target, child.lineno,
                                in_function))
            walk(child, inner)

    walk(tree, False)
    return out


def _owner(name: str, modules) -> str | None:
    """The project module (file) an imported name loads, or None (not ours)."""
    parts = name.split('.')
    for i in range(len(parts), 0, -1):
        if '.'.join(parts[:i]) in modules:
            return '.'.join(parts[:i])
    return None


def module_graph() -> dict[str, dict[str, list[int]]]:
    """{module: {imported project module: [lines]}} (no self-edges)."""
    modules = all_modules()
    graph: dict[str, dict[str, list[int]]] = {m: {} for m in modules}
    for m, path in modules.items():
        for name, line, _ in imports(m, path, modules):
            target = _owner(name, modules)
            if target is not None and target != m:
                graph[m].setdefault(target, []).append(line)
    return graph


def layer(module: str) -> str | None:
    """sea_vsic_ros's layer of ``module`` (None: another package)."""
    parts = module.split('.')
    if parts[0] != 'sea_vsic_ros':
        return None
    if len(parts) == 1 or parts[1] in BASE:
        return 'base'
    if parts[1] in LAYERS:
        return parts[1]
    return 'top'


def is_ros(name: str) -> bool:
    top = name.split('.')[0]
    return top in ROS_NAMES or top.endswith(ROS_SUFFIXES)


def circles(graph) -> list[list[str]]:
    """The strongly connected groups of more than one module (Tarjan), sorted."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on: set[str] = set()
    out = []

    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in sorted(graph.get(v, ())):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            group = []
            while True:
                w = stack.pop()
                on.discard(w)
                group.append(w)
                if w == v:
                    break
            if len(group) > 1:
                out.append(sorted(group))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return sorted(out)


def circle_edges(graph) -> set[tuple[str, str]]:
    """The edges that run inside a circle."""
    edges = set()
    for group in circles(graph):
        members = set(group)
        edges |= {(a, b) for a in group for b in graph[a] if b in members}
    return edges


def upward_edges(graph) -> set[tuple[str, str]]:
    """Imports from a lower sea_vsic_ros layer into a higher one."""
    bad = set()
    for a, targets in graph.items():
        la = layer(a)
        for b in targets:
            lb = layer(b)
            if la is not None and lb is not None and LAYERS[lb] > LAYERS[la]:
                bad.add((a, b))
    return bad


def ros_imports_in_ros_free_layers() -> list[str]:
    modules = all_modules()
    bad = []
    for m, path in modules.items():
        if layer(m) in ROS_FREE:
            bad += [f'{m}:{line} imports {name}' for name, line, _ in
                    imports(m, path, modules) if is_ros(name)]
    return bad


def function_imports() -> list[tuple[str, int, str]]:
    """(module, line, name) of every import written inside a function."""
    modules = all_modules()
    return [(m, line, name) for m, path in modules.items()
            for name, line, inside in imports(m, path, modules) if inside]


#: the word a comment on an import inside a function (its line or the line above) uses
#: to say why the import waits for the call
LAZY_WORD = 'lazy'


def unexplained_function_imports() -> dict[str, list[int]]:
    """{module: [lines]} of imports inside functions that no ``lazy`` comment explains:
    on the import's line, or on the comment line above the run of imports it is in."""
    modules = all_modules()
    out: dict[str, list[int]] = {}
    for m, line, _ in function_imports():
        lines = _source(modules[m])[0].splitlines()
        said = False
        i = line - 1
        while i >= 0:
            text = lines[i].strip()
            if '#' in text and LAZY_WORD in text.split('#', 1)[1].lower():
                said = True
                break
            if not text.startswith(('import ', 'from ')) and i != line - 1:
                break
            i -= 1
        if not said and line not in out.get(m, []):
            out.setdefault(m, []).append(line)
    return out


def package_graph() -> dict[str, dict[str, set[str]]]:
    """{package: {imported package: {importing modules}}} between the three packages."""
    modules = all_modules()
    graph: dict[str, dict[str, set[str]]] = {p: {} for p in PACKAGES}
    for m, path in modules.items():
        pkg = m.split('.')[0]
        for name, _, _ in imports(m, path, modules):
            top = name.split('.')[0]
            if top in PACKAGES and top != pkg:
                graph[pkg].setdefault(top, set()).add(m)
    return graph


def find_cycle(edges: dict[str, set[str]]) -> list[str] | None:
    """A cycle in a directed graph as a node path, or None."""
    state: dict[str, int] = {}
    stack: list[str] = []

    def visit(n):
        state[n] = 1
        stack.append(n)
        for m in sorted(edges.get(n, ())):
            if state.get(m) == 1:
                return stack[stack.index(m):] + [m]
            if m not in state:
                found = visit(m)
                if found:
                    return found
        stack.pop()
        state[n] = 2
        return None

    for n in sorted(edges):
        if n not in state:
            found = visit(n)
            if found:
                return found
    return None


def _describe(edges, graph) -> str:
    return '; '.join(f'{a} -> {b} (line {", ".join(map(str, sorted(set(graph[a][b]))))})'
                     for a, b in sorted(edges))


# -- the checks of the checks: each finds what it is for, so a pass is not vacuous ------

def test_find_cycle_and_circles_see_a_cycle():
    assert find_cycle({'a': {'b'}, 'b': {'c'}, 'c': {'a'}}) == ['a', 'b', 'c', 'a']
    assert find_cycle({'a': {'b'}, 'b': {'c'}, 'c': set()}) is None
    assert circles({'a': {'b'}, 'b': {'a', 'c'}, 'c': set()}) == [['a', 'b']]
    assert circles({'a': {'b'}, 'b': {'c'}, 'c': set()}) == []


def test_relative_imports_resolve_to_the_module_they_name(tmp_path):
    """``from .. import nodes`` inside core/ names sea_vsic_ros.nodes (not the package
    root), and an import inside a function is seen and marked as such."""
    src = tmp_path / 'm.py'
    src.write_text('from .. import nodes\nfrom ..nodes.contract import X\n'
                   'from . import blocks\n'
                   'def f():\n    import rclpy\n    from ..x import y\n')
    modules = {'sea_vsic_ros', 'sea_vsic_ros.nodes', 'sea_vsic_ros.nodes.contract',
               'sea_vsic_ros.core', 'sea_vsic_ros.core.blocks', 'sea_vsic_ros.core.m'}
    got = imports('sea_vsic_ros.core.m', src, modules)
    assert got == [('sea_vsic_ros.nodes', 1, False), ('sea_vsic_ros.nodes.contract', 2, False),
                   ('sea_vsic_ros.core.blocks', 3, False), ('rclpy', 5, True),
                   ('sea_vsic_ros.x', 6, True)]
    assert layer('sea_vsic_ros.core.m') == 'core' and layer('sea_vsic_ros.nodes') == 'nodes'
    assert layer('sea_vsic_ros.config') == 'base' and layer('sea_vsic_ros.bringup') == 'top'
    assert upward_edges({'sea_vsic_ros.core.m': {'sea_vsic_ros.nodes': [1]},
                         'sea_vsic_ros.nodes': {}}) == {('sea_vsic_ros.core.m',
                                                         'sea_vsic_ros.nodes')}
    assert is_ros('rclpy.node') and is_ros('diagnostic_msgs.msg') and not is_ros('numpy')


def test_the_module_graph_is_read():
    graph = module_graph()
    # known edges: a missing one would be a parsing failure, not a pass
    assert 'sea_vsic_ros.runtime.supervisor' in graph['sea_vsic_ros.runtime.cycle']
    assert 'sea_vsic_ros.runtime.loop' in graph['sea_vsic_ros.ethercat.cycle_thread']
    assert len(graph) > 100 and sum(map(len, graph.values())) > 200


# -- the rules ---------------------------------------------------------------------------

def _only_allowed(found, allowed, what, graph):
    """``found`` edges are the ``allowed`` ones: no new edge, and none listed that is gone."""
    new = found - allowed
    assert not new, f'{what}: ' + _describe(new, graph)
    gone = allowed - found
    assert not gone, f'allowed {what} no longer there (drop them from the list): {gone}'


def test_no_circle_between_files():
    graph = module_graph()
    _only_allowed(circle_edges(graph), ALLOWED_CIRCLE_EDGES, 'import circle between files',
                  graph)


def test_no_import_from_a_lower_layer_into_a_higher_one():
    graph = module_graph()
    _only_allowed(upward_edges(graph), ALLOWED_UPWARD_EDGES,
                  'import from a lower layer into a higher one', graph)


def test_no_ros_import_in_the_ros_free_layers():
    bad = ros_imports_in_ros_free_layers()
    assert not bad, bad


def test_imports_inside_functions_say_why():
    """An import inside a function is there to keep an optional or heavy dependency (or
    the ROS side of a ROS-free module) from loading with the module, and a comment with
    the word ``lazy`` says so. The files below still hold imports inside functions that
    do not say why (each to be moved to the top of its file or explained): their counts
    may only go down, and no other file may start such an import."""
    found = {m: len(v) for m, v in unexplained_function_imports().items()}
    grown = {m: (n, UNEXPLAINED_FUNCTION_IMPORTS.get(m, 0)) for m, n in found.items()
             if n > UNEXPLAINED_FUNCTION_IMPORTS.get(m, 0)}
    assert not grown, ('imports inside functions without a lazy comment '
                       '(module: (found, allowed)): ' + repr(grown))
    shrunk = {m: (found.get(m, 0), n) for m, n in UNEXPLAINED_FUNCTION_IMPORTS.items()
              if found.get(m, 0) < n}
    assert not shrunk, f'fewer than allowed (lower the counts): {shrunk}'


def test_sea_plant_sim_model_is_ros_free():
    """The simulator's model (and its batch simulator) run without ROS: the offline
    runner and the experiments' batch backend use them."""
    modules = all_modules()
    bad = [f'{m}:{line} imports {name}' for m, path in modules.items()
           if m.startswith('sea_plant_sim.model')
           for name, line, _ in imports(m, path, modules)
           if is_ros(name) or name.startswith(('sea_vsic_ros.nodes', 'sea_vsic_ros.bringup'))]
    assert not bad, bad


def test_no_import_cycle_between_packages():
    graph = package_graph()
    # the experiments use both lower packages, the simulator uses sea_vsic_ros: the
    # graph is not empty, so a missing edge would be a parsing failure, not a pass
    assert 'sea_vsic_ros' in graph['sea_plant_sim']
    assert {'sea_vsic_ros', 'sea_plant_sim'} <= set(graph['sea_experiments'])
    cycle = find_cycle({p: set(d) for p, d in graph.items()})
    assert cycle is None, (
        'package import cycle ' + ' -> '.join(cycle) + '; imported by: ' + '; '.join(
            f'{a} -> {b}: {", ".join(sorted(graph[a][b]))}'
            for a, b in zip(cycle, cycle[1:])))


def test_imported_packages_are_declared_in_package_xml():
    graph = package_graph()
    for pkg, deps in graph.items():
        xml = ET.parse(ROOT / 'src' / pkg / 'package.xml').getroot()
        declared = {e.text.strip() for e in xml
                    if e.tag in ('depend', 'exec_depend', 'build_export_depend')}
        missing = sorted(set(deps) - declared)
        assert not missing, f'{pkg} imports {missing} without declaring them in package.xml'


LIGHT = ('sea_experiments', 'sea_experiments.runs', 'sea_experiments.runs.domains')


def test_root_conftest_does_not_load_ros():
    """Every test imports the root conftest: it must not pull in rclpy, the nodes or the
    experiments' ROS runner (a ROS-free unit test stays ROS-free); from sea_experiments
    it takes only the DDS domain locks."""
    code = ('import sys, json; sys.path.insert(0, %r); import conftest; '
            'print(json.dumps(sorted(sys.modules)))' % str(ROOT))
    r = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                       env=dict(os.environ), timeout=120)
    assert r.returncode == 0, r.stdout + r.stderr
    loaded = json.loads(r.stdout.splitlines()[-1])
    assert 'pytest' in loaded and 'conftest' in loaded     # it did import the conftest
    bad = [m for m in loaded if m.split('.')[0] == 'rclpy'
           or m.startswith('sea_vsic_ros.nodes')
           or (m.startswith('sea_experiments') and m not in LIGHT)]
    assert not bad, f'the root conftest loads {bad}'


if __name__ == '__main__':      # the figures: python test/test_layers.py
    g = module_graph()
    fi = function_imports()
    print(json.dumps({
        'modules': len(g), 'edges': sum(map(len, g.values())),
        'circles': circles(g), 'upward': sorted(upward_edges(g)),
        'ros_in_ros_free': ros_imports_in_ros_free_layers(),
        'imports_inside_functions': len({(m, line) for m, line, _ in fi}),
        'unexplained': {m: len(v) for m, v in sorted(unexplained_function_imports().items())},
        'files_with_imports_inside_functions': len({m for m, _, _ in fi}),
    }, indent=1))
