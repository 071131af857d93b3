"""The layers point one way (issue #13): analysis/core -> plant model -> nodes ->
experiments, with no import cycle between the three packages, and every package that a
package's code imports declared in its package.xml.

Static: every ``import`` / ``from ... import`` in the packages' source (function-level
imports included; the packages' own tests excluded) is read with ``ast``.
"""

from __future__ import annotations

import ast
import json
import os
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ('sea_vsic_ros', 'sea_plant_sim', 'sea_experiments')


def _modules(pkg: str):
    base = ROOT / 'src' / pkg / pkg
    for path in sorted(base.rglob('*.py')):
        name = '.'.join(path.relative_to(base.parent).with_suffix('').parts)
        yield name.removesuffix('.__init__'), path


def _imports(module: str, path: Path, is_package: bool):
    """Absolute names imported by ``module`` (relative imports resolved)."""
    tree = ast.parse(path.read_text(), str(path))
    parts = module.split('.') if is_package else module.split('.')[:-1]
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for a in node.names:
                yield a.name
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = parts[:len(parts) - node.level + 1]
                yield '.'.join(base + ([node.module] if node.module else []))
            else:
                yield node.module


def package_graph() -> dict[str, dict[str, set[str]]]:
    """{package: {imported package: {importing modules}}} between the three packages."""
    graph: dict[str, dict[str, set[str]]] = {p: {} for p in PACKAGES}
    for pkg in PACKAGES:
        for module, path in _modules(pkg):
            for name in _imports(module, path, path.name == '__init__.py'):
                top = name.split('.')[0]
                if top in PACKAGES and top != pkg:
                    graph[pkg].setdefault(top, set()).add(module)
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


def test_find_cycle_sees_a_cycle():
    # the check itself: a cycle is found, a chain is not (so the test below is not vacuous)
    assert find_cycle({'a': {'b'}, 'b': {'c'}, 'c': {'a'}}) == ['a', 'b', 'c', 'a']
    assert find_cycle({'a': {'b'}, 'b': {'c'}, 'c': set()}) is None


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


def test_layers_inside_sea_vsic_ros():
    """The ROS-free core and analysis never import the nodes layer (nor rclpy)."""
    bad = []
    for module, path in _modules('sea_vsic_ros'):
        if not module.startswith(('sea_vsic_ros.core', 'sea_vsic_ros.analysis')):
            continue
        for name in _imports(module, path, path.name == '__init__.py'):
            if name.startswith(('sea_vsic_ros.nodes', 'rclpy', 'sea_vsic_ros.bringup')):
                bad.append(f'{module} imports {name}')
    assert not bad, bad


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
