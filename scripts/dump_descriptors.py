#!/usr/bin/env python3
"""The ROS descriptors each loop node declares, as JSON (what ``ros2 param describe``
shows: type, description, read-only, ranges, constraints, and the default).

    python scripts/dump_descriptors.py > after.json     # in a sourced worktree
    (cd /tmp/old && source env.sh && python scripts/dump_descriptors.py) > before.json
    python scripts/dump_descriptors.py --diff before.json after.json

Works on any commit whose nodes have a module-level ``specs()``; used to check that a
refactoring of the declarations keeps every descriptor the same or better.
"""

from __future__ import annotations

import argparse
import json
import sys

NODES = {'vsic_controller': 'sea_vsic_ros.nodes.vsic_controller',
         'reference_generator': 'sea_vsic_ros.nodes.reference_generator',
         'plant_sim': 'sea_plant_sim.plant_sim_node',
         'ethercat_bridge': 'sea_vsic_ros.nodes.ethercat_bridge'}


def dump() -> dict:
    import importlib
    out = {}
    for node, module in NODES.items():
        out[node] = {}
        for s in importlib.import_module(module).specs():
            d = s.descriptor()
            out[node][s.name] = {
                'type': d.type, 'default': s.default, 'read_only': d.read_only,
                'description': d.description,
                'additional_constraints': d.additional_constraints,
                'floating_point_range': [[r.from_value, r.to_value]
                                         for r in d.floating_point_range],
                'integer_range': [[r.from_value, r.to_value] for r in d.integer_range]}
    return out


def diff(before: dict, after: dict) -> list[str]:
    lines = []
    for node in before:
        a, b = before[node], after.get(node, {})
        for name in sorted(set(a) - set(b)):
            lines.append(f'{node}: - {name}')
        for name in sorted(set(b) - set(a)):
            lines.append(f'{node}: + {name}')
        for name in sorted(set(a) & set(b)):
            for key in a[name]:
                if a[name][key] != b[name].get(key):
                    lines.append(f'{node}: {name}.{key}: {a[name][key]!r} -> '
                                 f'{b[name].get(key)!r}')
    return lines


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--diff', nargs=2, metavar=('BEFORE', 'AFTER'))
    a = ap.parse_args(argv)
    if a.diff:
        with open(a.diff[0]) as f0, open(a.diff[1]) as f1:
            print('\n'.join(diff(json.load(f0), json.load(f1))))
        return 0
    json.dump(dump(), sys.stdout, indent=1, default=str)
    print()
    return 0


if __name__ == '__main__':
    sys.exit(main())
