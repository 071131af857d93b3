"""The ROS 2 params file of one run, written from a validated ``SystemConfig``: the
shared plant/loop values under ``/**`` and each node's own sections."""

from __future__ import annotations

from pathlib import Path
from typing import Any, Mapping

from sea_vsic_ros.config import SystemConfig

NODE_SECTIONS = {
    'vsic_controller': ('torque_controller.', 'motion_controller.', 'velocity_filter.',
                        'passivity_guard', 'passivity_model'),
    'reference_generator': ('environment.', 'passivity_guard', 'passivity_model'),
}
SHARED = ('plant.', 'loop.', 'command_mode')
SIM_SUITE = ('plant_sim', 'reference_generator', 'vsic_controller')


def _nest(flat: Mapping[str, Any]) -> dict:
    out: dict = {}
    for k, v in flat.items():
        d = out
        parts = k.split('.')
        for p in parts[:-1]:
            d = d.setdefault(p, {})
        d[parts[-1]] = v
    return out


def node_parameters(cfg: SystemConfig) -> dict[str, dict[str, Any]]:
    """Flat parameters of ``cfg`` split into the sections each node declares."""
    flat = cfg.to_flat()
    shared = {k: v for k, v in flat.items() if k.startswith(SHARED)}
    per = {n: {k: v for k, v in flat.items() if k.startswith(p)}
           for n, p in NODE_SECTIONS.items()}
    return {'/**': shared, **per}


def write_params_file(path: str | Path, cfg: SystemConfig,
                      plant_sim: Mapping[str, Any] | None = None,
                      controller_extra: Mapping[str, Any] | None = None) -> Path:
    """ROS 2 params file for the three nodes from one configuration."""
    import yaml
    sections = node_parameters(cfg)
    if controller_extra:
        sections['vsic_controller'].update(controller_extra)
    if plant_sim:
        sections['plant_sim'] = dict(plant_sim)
    doc = {}
    for name, flat in sections.items():
        key = name if name == '/**' else f'/**/{name}'
        doc[key] = {'ros__parameters': _nest(flat)}
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(yaml.safe_dump(doc, sort_keys=False))
    return path
