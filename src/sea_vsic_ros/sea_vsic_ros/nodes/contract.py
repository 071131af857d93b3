"""The message contract of the suite (docs/architecture.md section 3), in one place.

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
import re
import struct
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from builtin_interfaces.msg import Time as TimeMsg
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy, DurabilityPolicy
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import JointState

from ..runtime.plant_state import PlantState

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
RECORD_START_SERVICE = 'record/start'   # std_srvs/Trigger: composed suite, into record.path
RECORD_STOP_SERVICE = 'record/stop'     # std_srvs/Trigger: composed suite, close the bag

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


# -- serialized fast path ----------------------------------------------------------------
# rclpy's publish(msg) converts the Python message to C and serializes it: ~90 us for a
# JointState here, against ~45 us for publish(bytes) of the same CDR. The loop nodes
# publish these bytes; subscribers receive ordinary JointState messages. Each layout is
# the XCDR1 little-endian encoding of the message the make_* function of the same name
# builds (test_contract checks that rclpy deserializes them to equal messages).

@lru_cache(maxsize=None)
def _jointstate_layout(names: tuple[str, ...], n_pos: int, n_vel: int, n_eff: int,
                       frame_id: str = '') -> tuple[struct.Struct, tuple[bytes, ...]]:
    """(struct.Struct, constant strings) for the CDR of a JointState with these names and
    array lengths: pack(encapsulation, sec, nanosec, frame_id, len(names), *names,
    len(position), *position, ...). Alignment is relative to the byte after the 4-byte
    encapsulation header; an empty array gets no alignment padding (as Fast CDR)."""
    fmt = ['<4s']                        # encapsulation: CDR_LE, options 0
    pos = 0

    def align(n):
        nonlocal pos
        pad = (-pos) % n
        if pad:
            fmt.append(f'{pad}x')
            pos += pad

    def raw(f, size):
        nonlocal pos
        fmt.append(f)
        pos += size

    def string(text):
        b = text.encode()
        align(4)
        raw(f'{4 + len(b) + 1}s', 4 + len(b) + 1)
        return struct.pack('<I', len(b) + 1) + b + b'\x00'

    consts = []
    raw('iI', 8)                         # header.stamp
    consts.append(string(frame_id))
    align(4)
    raw('I', 4)
    for n in names:
        consts.append(string(n))
    for count in (n_pos, n_vel, n_eff):
        align(4)
        raw('I', 4)
        if count:
            align(8)
            raw(f'{count}d', 8 * count)
    layout = struct.Struct(''.join(fmt))
    return layout, tuple(consts)


def _jointstate_cdr(stamp_ns: int, names: tuple[str, ...], position=(), velocity=(),
                    effort=()) -> bytes:
    layout, (frame, *name_bytes) = _jointstate_layout(names, len(position), len(velocity),
                                                      len(effort))
    sec, nanosec = divmod(int(stamp_ns), 1_000_000_000)
    return layout.pack(b'\x00\x01\x00\x00', sec, nanosec, frame, len(names), *name_bytes,
                       len(position), *position, len(velocity), *velocity,
                       len(effort), *effort)


def serialize_state(s: 'PlantState') -> bytes:
    """CDR of ``make_state(s)``, for ``Publisher.publish(bytes)``."""
    return _jointstate_cdr(s.stamp_ns, STATE_NAMES, (float(s.th_m), float(s.th_e)),
                           (float(s.w_m), float(s.w_e)), (float(s.tau_m), float(s.tau_s)))


def serialize_reference(stamp_ns: int, tau_d: float) -> bytes:
    """CDR of ``make_reference(stamp_ns, tau_d)``."""
    return _jointstate_cdr(stamp_ns, (END_EFFECTOR,), effort=(float(tau_d),))


def serialize_command(cmd: 'Command') -> bytes:
    """CDR of ``make_command(cmd)``."""
    if cmd.mode == 'torque':
        return _jointstate_cdr(cmd.stamp_ns, (MOTOR,), effort=(float(cmd.value),))
    if cmd.mode == 'velocity':
        return _jointstate_cdr(cmd.stamp_ns, (MOTOR,), velocity=(float(cmd.value),))
    raise ValueError(f'unknown command mode {cmd.mode!r}')  # pragma: no cover


def _unpack_jointstate(data: bytes, names: tuple[str, ...], n_pos: int, n_vel: int,
                       n_eff: int):
    """(stamp_ns, position, velocity, effort) if ``data`` is exactly the CDR layout of
    that JointState shape (little endian, frame_id ''), else None (the caller falls back
    to full deserialization, which also explains what is wrong)."""
    layout, consts = _jointstate_layout(names, n_pos, n_vel, n_eff)
    if not layout.size <= len(data) <= layout.size + 8 or data[:2] != b'\x00\x01':
        return None                      # up to 8 bytes of trailing alignment tolerated
    v = layout.unpack_from(data)
    k = 5 + len(names)                   # encap, sec, nanosec, frame_id, len(names), names
    if v[3] != consts[0] or v[4] != len(names) or v[5:k] != consts[1:] or v[k] != n_pos:
        return None
    pos = v[k + 1:k + 1 + n_pos]
    k += 1 + n_pos
    if v[k] != n_vel:
        return None
    vel = v[k + 1:k + 1 + n_vel]
    k += 1 + n_vel
    if v[k] != n_eff:
        return None
    return v[1] * 1_000_000_000 + v[2], pos, vel, v[k + 1:k + 1 + n_eff]


@lru_cache(maxsize=None)
def _jointstate_bulk_layout(names: tuple[str, ...], n_pos: int, n_vel: int, n_eff: int):
    """Byte offsets of ``_jointstate_layout``'s fields, for ``unpack_jointstate_bulk``:
    (size, the offsets ``_unpack_jointstate`` checks, their bytes, offset of sec,
    offset of nanosec, offsets of the position/velocity/effort blocks). Derived from
    the same struct format, so that the bulk decoder accepts exactly what the
    per-message one does (padding and the encapsulation options are not checked)."""
    layout, consts = _jointstate_layout(names, n_pos, n_vel, n_eff)
    fields = []                         # (offset, size) of each value the format unpacks
    off = 0
    for count, code in re.findall(r'(\d*)([a-zA-Z])', layout.format.lstrip('<')):
        n = int(count) if count else 1
        if code == 'x':
            off += n
        elif code == 's':
            fields.append((off, n))
            off += n
        else:
            size = struct.calcsize('<' + code)
            fields.extend((off + i * size, size) for i in range(n))
            off += n * size
    assert off == layout.size
    template = layout.pack(b'\x00\x01\x00\x00', 0, 0, consts[0], len(names), *consts[1:],
                           n_pos, *([0.0] * n_pos), n_vel, *([0.0] * n_vel),
                           n_eff, *([0.0] * n_eff))
    checked = list(range(2))            # the encapsulation's CDR_LE, as data[:2]
    k = 3                               # fields: encap, sec, nanosec, frame_id, len(names)...
    for _ in range(2 + len(names)):     # frame_id, len(names), names
        checked.extend(range(fields[k][0], fields[k][0] + fields[k][1]))
        k += 1
    blocks = []
    for count in (n_pos, n_vel, n_eff):
        checked.extend(range(fields[k][0], fields[k][0] + 4))   # the array length
        blocks.append(fields[k + 1][0] if count else 0)
        k += 1 + count
    checked = np.array(checked)
    return (layout.size, checked, np.frombuffer(template, np.uint8)[checked],
            fields[1][0], fields[2][0], tuple(blocks))


def unpack_jointstate_bulk(records, names: tuple[str, ...], n_pos: int, n_vel: int,
                           n_eff: int):
    """``_unpack_jointstate`` of many serialized messages at once (a bag read back):
    ``(rows, stamp_ns, values)`` for the records that are exactly that layout with no
    trailing bytes: their indices, int64 stamps and float64 values (n, n_pos + n_vel +
    n_eff) = position, velocity, effort. Every other record (trailing alignment, another
    shape, anything undecodable) is left to the caller's per-message parser, which
    explains what is wrong."""
    size, checked, expected, sec_at, nsec_at, blocks = _jointstate_bulk_layout(
        names, n_pos, n_vel, n_eff)
    lengths = np.fromiter(map(len, records), np.int64, len(records))
    rows = np.flatnonzero(lengths == size)
    buf = np.frombuffer(b''.join([records[i] for i in rows]), np.uint8).reshape(-1, size)
    ok = (buf[:, checked] == expected).all(axis=1)
    rows, buf = rows[ok], buf[ok]

    def column(at, dtype, n=1):
        width = np.dtype(dtype).itemsize
        return np.ascontiguousarray(buf[:, at:at + n * width]).view(dtype).reshape(-1, n)

    stamp = column(sec_at, '<i4')[:, 0].astype(np.int64) * 1_000_000_000 + \
        column(nsec_at, '<u4')[:, 0].astype(np.int64)
    values = np.hstack([column(at, '<f8', n) for at, n in zip(blocks, (n_pos, n_vel, n_eff))
                        if n]) if n_pos + n_vel + n_eff else np.zeros((len(rows), 0))
    return rows, stamp, values


def _deserialize(data: bytes):
    try:
        return deserialize_message(data, JointState)
    except Exception:  # noqa: BLE001 - any undecodable payload is a malformed message
        return None


def parse_state_cdr(data: bytes) -> tuple['PlantState | None', str]:
    """``parse_state`` of a serialized message (a ``raw=True`` subscription): a fixed
    layout check and ``struct.unpack`` for the normal message, full deserialization and
    ``parse_state`` (same verdicts and reasons) for anything else."""
    fast = _unpack_jointstate(data, STATE_NAMES, 2, 2, 2)
    if fast is None:
        msg = _deserialize(data)
        return (None, 'undecodable state message') if msg is None else parse_state(msg)
    stamp, pos, vel, eff = fast
    if not _all_finite((*pos, *vel, *eff)):
        return None, 'state has non-finite values'
    return PlantState(stamp, *pos, *vel, *eff), ''


def parse_reference_cdr(data: bytes) -> tuple[tuple[int, float] | None, str]:
    """``parse_reference`` of a serialized message (see ``parse_state_cdr``)."""
    fast = _unpack_jointstate(data, (END_EFFECTOR,), 0, 0, 1)
    if fast is None:
        msg = _deserialize(data)
        return (None, 'undecodable reference message') if msg is None else \
            parse_reference(msg)
    stamp, _, _, (tau_d,) = fast
    if not math.isfinite(tau_d):
        return None, 'reference tau_d is non-finite'
    return (stamp, float(tau_d)), ''


def parse_command_cdr(data: bytes, mode: str) -> tuple['Command | None', str]:
    """``parse_command`` of a serialized message (see ``parse_state_cdr``)."""
    fast = _unpack_jointstate(data, (MOTOR,), 0, 1, 0) if mode == 'velocity' else \
        _unpack_jointstate(data, (MOTOR,), 0, 0, 1)
    if fast is None:
        msg = _deserialize(data)
        return (None, 'undecodable command message') if msg is None else \
            parse_command(msg, mode)
    stamp, _, vel, eff = fast
    value = (vel or eff)[0]
    if not math.isfinite(value):
        return None, 'command value is non-finite'
    return Command(stamp, mode, float(value)), ''


# -- plant/state -------------------------------------------------------------------------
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
