"""The one place where the nodes meet the ROS-free core (issue 4) and its names.

Nodes call these functions instead of the core constructors so that the mapping from
flat ROS parameters to core objects (limits, plant options, environments) is written
once and shared by the controller, the reference generator, the simulator node, the
EtherCAT bridge and the tests that run the core directly.
"""

from __future__ import annotations

from typing import Any, Mapping

from ..config import SystemConfig
from .params import BIG, ParamSpec

#: Structural-change policy: controller type changes (torque_controller.type,
#: motion_controller.type) are applied between two cycles when the core's reconfigure
#: supports it bumplessly; otherwise they are rejected. See vsic_controller.py.
STRUCTURAL_CHANGE_BETWEEN_CYCLES = True


# -- controller limits ---------------------------------------------------------------------
def controller_limit_specs() -> list[ParamSpec]:
    """``limits.*`` of ``ControllerLimits`` (output/pedal side, as the core defines them);
    read-only: a safety limit is not loosened at run time (restart with a new file)."""
    return [
        ParamSpec('limits.torque', 100.0, 'double', 'saturation of the motor torque command '
                  'tau_m, output side (n * motor torque)', 'Nm', 1e-9, BIG, read_only=True),
        ParamSpec('limits.velocity', 100.0, 'double', 'saturation of the velocity reference '
                  'w_ref, output side (motor velocity / n)', 'rad/s', 1e-9, BIG, read_only=True),
        ParamSpec('limits.deflection', 0.5, 'double', 'spring deflection |th_e - th_m| above '
                  'which the controller latches a zero command and refuses to output',
                  'rad', 1e-9, BIG, read_only=True),
        ParamSpec('limits.bumpless_time_constant', 0.05, 'double', 'decay time of the output '
                  'offset that makes a gain change bumpless (0 = off)', 's', 0.0, 10.0,
                  read_only=True),
    ]


def controller_limits(flat: Mapping[str, Any]):
    from ..core import ControllerLimits
    return ControllerLimits.from_flat(flat)


def build_controller(cfg: SystemConfig, limits):
    from ..core import VSICController
    return VSICController(cfg, limits)


def prepare_controller(cfg: SystemConfig, limits):
    """Build (dry run: discretisation, stability check) and return ``(cfg, blocks,
    limits)`` for ``VSICController.reconfigure(built=...)``; module-level so that the
    guard worker process can run it."""
    return build_controller(cfg, limits).prepared()


def prepare_reference(cfg: SystemConfig, bumpless_time_constant: float = 0.05):
    """Dry run of ``build_reference`` (module-level, for the guard worker)."""
    build_reference(cfg, bumpless_time_constant)
    return True


def reference_specs() -> list[ParamSpec]:
    return [ParamSpec('bumpless_time_constant', 0.05, 'double', 'decay time of the tau_d '
                      'offset that makes a VE change bumpless (0 = off)', 's', 0.0, 10.0,
                      read_only=True)]


def build_reference(cfg: SystemConfig, bumpless_time_constant: float = 0.05):
    from ..core import ReferenceGenerator
    return ReferenceGenerator(cfg.environment, cfg.loop.period,
                              bumpless_time_constant=bumpless_time_constant)
