"""The controller node's side of the run-time monitor (issue 14): parameters, the
``controller/monitor`` message and the diagnostics entries.

The numerics are ``sea_vsic_ros.core.monitor`` (ROS-free); this module only maps flat
ROS parameters to ``MonitorParams`` and monitor snapshots to messages, so any node that
steps the core controller (the three-process ``vsic_controller``, a composed loop) can
use the same four functions.

``controller/monitor`` (sensor_msgs/JointState, the suite's message type): one message
every ``passivity_observer.publish_decimation`` cycles, stamped with the state's stamp;
``name`` = :data:`MONITOR_FIELDS`, ``position`` = their values (SI units, see
docs/monitor.md; ``samples`` = samples observed since start / the last reset). The
``*_predicted`` fields are ``analysis.rendered`` of the combined
parameters in force (NaN while the reference generator's values are unknown).
"""

from __future__ import annotations

import math
from typing import Any, Mapping

from .params import BIG, ParamSpec

MONITOR_TOPIC = 'controller/monitor'
RESET_SERVICE = 'controller/monitor/reset'     # std_srvs/Trigger: observer back to E0

#: ``name`` of a controller/monitor message, in order
MONITOR_FIELDS = ('samples', 'energy', 'energy_min', 'pc_conductance', 'pc_energy',
                  'oscillation_torque_rms', 'oscillation_angle_rms', 'oscillation_frequency',
                  'oscillation_alarm', 'generation_events',
                  'kvir_estimate', 'bvir_estimate', 'mvir_estimate',
                  'kvir_predicted', 'bvir_predicted', 'mvir_predicted',
                  'pc_floor', 'actuator_energy')


def monitor_specs() -> list[ParamSpec]:
    """The declarations of ``MonitorParams`` (core.monitor) plus the publish rate."""
    from ..core.monitor import MODES, REACTIONS, MonitorParams
    d = MonitorParams()
    return [
        ParamSpec('passivity_observer.mode', d.mode, 'string', 'run-time monitor: off, '
                  'monitor (energy observer, oscillation detector, rendered-impedance '
                  'estimate; flags only) or control (plus the passivity controller)',
                  choices=MODES),
        ParamSpec('passivity_observer.initial_energy', d.initial_energy, 'double',
                  'observer energy E0 at start and after a reset (energy the pedal may '
                  'return before generation is flagged)', 'J', 0.0, BIG),
        ParamSpec('passivity_observer.max_conductance', d.max_conductance, 'double',
                  'bound of the passivity controller\'s conductance beta added to the '
                  'velocity reference (w_ref += beta tau_s while E < 0)', 'rad/(s Nm)',
                  0.0, BIG),
        ParamSpec('passivity_observer.return_energy', d.return_energy, 'double',
                  'after a generation event, the energy the port may give back of what it '
                  'absorbed while the passivity controller is armed (the floor it keeps E '
                  'above follows E up, less this); 0 = the oscillation decays to rest', 'J',
                  0.0, BIG),
        ParamSpec('passivity_observer.hold_time', d.hold_time, 'double', 'the passivity '
                  'controller stays armed this long after its last action (then its '
                  'floor stays where it is)', 's', 0.0, BIG),
        ParamSpec('passivity_observer.publish_decimation', 100, 'int', 'publish '
                  'controller/monitor every this many cycles', 'cycles', 1, 10**6),
        ParamSpec('oscillation.reaction', d.osc_reaction, 'string', 'on a sustained '
                  'oscillation: warn (diagnostics) or safe_state (latched zero command; '
                  'the controller refuses to output)', choices=REACTIONS),
        ParamSpec('oscillation.cutoff', d.osc_cutoff, 'double', 'corner of the 2nd-order '
                  'high-pass before the RMS (slower motion is the person\'s)', 'rad/s',
                  1e-6, BIG),
        ParamSpec('oscillation.window', d.osc_window, 'double', 'RMS averaging time', 's',
                  1e-6, BIG),
        ParamSpec('oscillation.sustain', d.osc_sustain, 'double', 'RMS above threshold '
                  'for this long = oscillation alarm', 's', 0.0, BIG),
        ParamSpec('oscillation.torque_threshold', d.osc_torque_threshold, 'double',
                  'RMS of the band-passed tau_s that counts as oscillation', 'Nm', 1e-12, BIG),
        ParamSpec('oscillation.angle_threshold', d.osc_angle_threshold, 'double',
                  'RMS of the band-passed th_e that counts as oscillation', 'rad', 1e-12, BIG),
        ParamSpec('fidelity.forgetting', d.rls_forgetting, 'double', 'RLS forgetting factor '
                  'lambda of the rendered K/B/M estimate (window ~ Ts/(1 - lambda))', '-',
                  0.5, 1.0),
        ParamSpec('fidelity.cutoff', d.rls_cutoff, 'double', 'corner of the RLS regressor '
                  'low-pass L(s)', 'rad/s', 1e-6, BIG),
    ]


MONITOR_NAMES = frozenset(s.name for s in monitor_specs())


def monitor_params(flat: Mapping[str, Any]):
    from ..core.monitor import MonitorParams
    return MonitorParams.from_flat(flat)


def wrap_controller(core, flat: Mapping[str, Any]):
    """The core controller with the monitor layer (mode off: the step unchanged)."""
    from ..core.monitor import MonitoredController
    return MonitoredController(core, monitor_params(flat))


def predicted(cfg) -> dict:
    """analysis.rendered of ``cfg`` (NaN on no cfg or an analysis error)."""
    nan = {'stiffness': math.nan, 'damping': math.nan, 'mass': math.nan}
    if cfg is None:
        return nan
    try:
        from ..analysis import rendered
        return rendered(cfg)
    except Exception:  # noqa: BLE001 - a prediction must never stop the loop
        return nan


def monitor_message(stamp_ns: int, snap: dict, pred: dict):
    """controller/monitor as a JointState (name = MONITOR_FIELDS)."""
    from sensor_msgs.msg import JointState
    from . import contract as c
    m = JointState()
    m.header.stamp = c.ns_to_stamp(stamp_ns)
    vals = dict(snap)
    vals['oscillation_alarm'] = 1.0 if snap['oscillation_alarm'] else 0.0
    vals['kvir_predicted'] = pred['stiffness']
    vals['bvir_predicted'] = pred['damping']
    vals['mvir_predicted'] = pred['mass']
    m.name = list(MONITOR_FIELDS)
    m.position = [float(vals[k]) for k in MONITOR_FIELDS]
    return m


def diagnostics(monitor, pred: dict, last_generation_stamp_ns) -> dict:
    """Diagnostics entries (``monitor_*``) of a RuntimeMonitor."""
    s = monitor.snapshot()
    out = {'monitor_mode': monitor.params.mode}
    if not monitor.active:
        return out
    out.update({
        'monitor_energy': s['energy'], 'monitor_energy_min': s['energy_min'],
        'monitor_generation_events': s['generation_events'],
        'monitor_pc_energy': s['pc_energy'], 'monitor_pc_active_samples': s['pc_active_samples'],
        'monitor_pc_floor': s['pc_floor'],
        'monitor_pc_armed': 'true' if s['pc_armed'] else 'false',
        'monitor_actuator_energy': s['actuator_energy'],
        'monitor_oscillation_alarms': s['oscillation_alarms'],
        'monitor_oscillation_torque_rms': s['oscillation_torque_rms'],
        'monitor_oscillation_frequency': s['oscillation_frequency'],
        'monitor_kvir_estimate': s['kvir_estimate'],
        'monitor_bvir_estimate': s['bvir_estimate'],
        'monitor_mvir_estimate': s['mvir_estimate'],
        'monitor_kvir_predicted': pred['stiffness'],
        'monitor_bvir_predicted': pred['damping'],
        'monitor_mvir_predicted': pred['mass'],
    })
    if last_generation_stamp_ns is not None:
        out['monitor_last_generation_stamp_ns'] = last_generation_stamp_ns
    if monitor.latched:
        out['monitor_latched'] = monitor.latched
    return out
