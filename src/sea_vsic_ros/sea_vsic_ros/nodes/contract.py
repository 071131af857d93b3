"""The message contract of the suite (ARCHITECTURE.md section 3), in one place.

Everything a node needs to talk to the others: topic and service names (relative, so
the default namespace ``/sea`` applies), QoS, and builders/validators for the three
``sensor_msgs/JointState`` messages. The plant simulator and the EtherCAT bridge both
implement the *plant side* of this contract (publish ``plant/state``, consume
``controller/command``, serve ``plant/enable``/``plant/estop``/``plant/impact``).

Validation never raises at run time: a malformed message (wrong names, wrong array
lengths, non-finite values, missing stamp) gives ``None`` plus a short reason that the
node counts in its diagnostics, and the message is dropped.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy, DurabilityPolicy
from sensor_msgs.msg import JointState
from builtin_interfaces.msg import Time as TimeMsg

# -- names ---------------------------------------------------------------------------------
STATE_TOPIC = 'plant/state'
REFERENCE_TOPIC = 'reference/torque'
COMMAND_TOPIC = 'controller/command'
CLOCK_TOPIC = '/clock'
DIAGNOSTICS_TOPIC = '/diagnostics'
ENABLE_SERVICE = 'plant/enable'      # std_srvs/SetBool
ESTOP_SERVICE = 'plant/estop'        # std_srvs/Trigger
IMPACT_SERVICE = 'plant/impact'      # std_srvs/Trigger
START_SERVICE = 'plant/start'        # std_srvs/Trigger: lockstep with autostart false

DEFAULT_NAMESPACE = '/sea'
PLANT_NODE = 'plant_sim'
CONTROLLER_NODE = 'vsic_controller'
REFERENCE_NODE = 'reference_generator'

MOTOR = 'motor'
END_EFFECTOR = 'end_effector'
STATE_NAMES = (MOTOR, END_EFFECTOR)


def loop_qos(depth: int = 100) -> QoSProfile:
    """Reliable, volatile, keep-last ``depth``: the loop topics.

    Reliable so that lockstep never loses a step; keep-last so that a slow subscriber
    (a recorder) can never block the real-time publisher.
    """
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=int(depth),
                      reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.VOLATILE)


def input_qos(mode: str, depth: int = 100) -> QoSProfile:
    """Subscriptions of the loop topics: lockstep -> reliable keep-last ``depth`` (never
    lose a step); realtime -> best-effort keep-last 1 (only the freshest sample matters;
    a backlog would turn into latency). Both match the reliable publishers."""
    if mode == 'realtime':
        return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                          reliability=ReliabilityPolicy.BEST_EFFORT,
                          durability=DurabilityPolicy.VOLATILE)
    return loop_qos(depth)


# -- stamps ----------------------------------------------------------------------------
def stamp_to_ns(stamp: TimeMsg) -> int:
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


def ns_to_stamp(ns: int) -> TimeMsg:
    ns = int(ns)
    return TimeMsg(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def step_stamp_ns(k: int, period_ns: int) -> int:
    """Lockstep sample time of step k: exactly k * Ts in integer nanoseconds."""
    return int(k) * int(period_ns)


def period_ns(rate_hz: float) -> int:
    return int(round(1e9 / float(rate_hz)))


# -- plant/state -------------------------------------------------------------------------
@dataclass(frozen=True)
class PlantState:
    """One sample of ``plant/state`` (output-side angles as the plant reports them).

    th_m: motor position [rad] (reported at the output side, i.e. divided by n);
    th_e: end-effector position [rad]; w_m, w_e: velocities [rad/s];
    tau_m: torque applied by the motor [Nm] (0 in the safe state);
    tau_s: spring torque measured from the deflection, K (th_e - th_m) [Nm].
    """

    stamp_ns: int
    th_m: float
    th_e: float
    w_m: float
    w_e: float
    tau_m: float
    tau_s: float


def make_state(s: PlantState, frame_id: str = '') -> JointState:
    msg = JointState()
    msg.header.stamp = ns_to_stamp(s.stamp_ns)
    msg.header.frame_id = frame_id
    msg.name = list(STATE_NAMES)
    msg.position = [float(s.th_m), float(s.th_e)]
    msg.velocity = [float(s.w_m), float(s.w_e)]
    msg.effort = [float(s.tau_m), float(s.tau_s)]
    return msg


def _all_finite(values) -> bool:
    return all(math.isfinite(v) for v in values)


def parse_state(msg: JointState) -> tuple[PlantState | None, str]:
    """``(PlantState, '')`` or ``(None, reason)`` for a malformed/non-finite message."""
    if list(msg.name) != list(STATE_NAMES):
        return None, f'state names {list(msg.name)} != {list(STATE_NAMES)}'
    if len(msg.position) != 2 or len(msg.velocity) != 2 or len(msg.effort) != 2:
        return None, ('state needs 2 positions, 2 velocities, 2 efforts; got '
                      f'{len(msg.position)}/{len(msg.velocity)}/{len(msg.effort)}')
    values = (*msg.position, *msg.velocity, *msg.effort)
    if not _all_finite(values):
        return None, 'state has non-finite values'
    return PlantState(stamp_to_ns(msg.header.stamp), *msg.position, *msg.velocity,
                      *msg.effort), ''


# -- reference/torque ------------------------------------------------------------------
def make_reference(stamp_ns: int, tau_d: float) -> JointState:
    msg = JointState()
    msg.header.stamp = ns_to_stamp(stamp_ns)
    msg.name = [END_EFFECTOR]
    msg.effort = [float(tau_d)]
    return msg


def parse_reference(msg: JointState) -> tuple[tuple[int, float] | None, str]:
    if list(msg.name) != [END_EFFECTOR]:
        return None, f'reference names {list(msg.name)} != [{END_EFFECTOR!r}]'
    if len(msg.effort) != 1 or len(msg.position) not in (0, 1) or len(msg.velocity) != 0:
        return None, 'reference needs exactly one effort [tau_d]'
    if not math.isfinite(msg.effort[0]):
        return None, 'reference tau_d is non-finite'
    return (stamp_to_ns(msg.header.stamp), float(msg.effort[0])), ''


# -- controller/command ------------------------------------------------------------------
@dataclass(frozen=True)
class Command:
    """``controller/command``: mode 'torque' -> value is tau_m [Nm] (motor side of the
    transmission as the core defines it); mode 'velocity' -> value is w_ref [rad/s]."""

    stamp_ns: int
    mode: str
    value: float


def make_command(c: Command) -> JointState:
    msg = JointState()
    msg.header.stamp = ns_to_stamp(c.stamp_ns)
    msg.name = [MOTOR]
    if c.mode == 'torque':
        msg.effort = [float(c.value)]
    elif c.mode == 'velocity':
        msg.velocity = [float(c.value)]
    else:  # pragma: no cover - config validation forbids it
        raise ValueError(f'unknown command mode {c.mode!r}')
    return msg


def parse_command(msg: JointState, mode: str) -> tuple[Command | None, str]:
    """Validate a command for a plant running in ``mode`` ('torque' | 'velocity')."""
    if list(msg.name) != [MOTOR]:
        return None, f'command names {list(msg.name)} != [{MOTOR!r}]'
    if len(msg.position) != 0:
        return None, 'command must not carry a position'
    if mode == 'torque':
        if len(msg.effort) != 1 or len(msg.velocity) != 0:
            return None, 'torque-mode command needs exactly one effort and no velocity'
        value = msg.effort[0]
    else:
        if len(msg.velocity) != 1 or len(msg.effort) != 0:
            return None, 'velocity-mode command needs exactly one velocity and no effort'
        value = msg.velocity[0]
    if not math.isfinite(value):
        return None, 'command value is non-finite'
    return Command(stamp_to_ns(msg.header.stamp), mode, float(value)), ''
