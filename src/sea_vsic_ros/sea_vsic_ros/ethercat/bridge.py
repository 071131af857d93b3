"""The EtherCAT bridge's cyclic logic: ROS-free, transport-agnostic.

One ``EthercatBridge.step()`` per cycle: build the output image (controlword from the
CiA 402 sequencer, mode of operation, setpoint), write it (length-checked), exchange
process data, check the working counter, decode the inputs into a ``PlantSample``
(output side of the transmission, the plant/state contract), run the safety checks.

Units: everything the bridge exposes is at the OUTPUT (pedal) side, as the simulator
reports it (th_m = motor angle / n, w_m = motor velocity / n, tau_m = n * motor
torque; command tau_m [Nm] or w_ref [rad/s] at the output side). The slave config's
factors scale raw counts to motor-side SI units; the bridge applies n.
tau_s = K (th_e - th_m): from the spring deflection encoder directly (K * deflection)
or from the end-effector encoder (K * (th_e - th_m)), whichever the config maps.

Safety: the plant-side supervisor every plant host shares (``runtime.supervisor.
PlantSupervisor``: command watchdog, estop, latch, deflection/torque/velocity limits,
torque-rate clamp, non-finite refusal, enable) plus what only a bus has: ``wkc_miss_limit``
consecutive working-counter misses, AL state != OP (or AL error), drive fault, enable
timeout -> zero setpoints and ``disable voltage``, latched until an explicit
``set_enabled(True)``. After enable the command limit ramps up over ``enable_ramp_s``.

Two ways to run a cycle: ``step()`` (the standalone ``ethercat_bridge`` node: the latest
``set_command()`` goes through the supervisor, then write -> exchange -> read), or the
composed loop's ``runtime.cycle.Cycle`` with ``read_cycle()`` (exchange -> read) and
``write_cycle(applied)`` (the supervisor already ran in the cycle) as the plant.
Bus failures additionally start a bounded, rate-limited recovery that escalates
from reconfiguration (acknowledge / reconfigure / re-address the slave, back to OP)
to a full re-initialisation (close, scan, map, OP): that and the bring-up are
``bus_lifecycle.BusLifecycle``, the bridge's base class. The standalone node's cycle
thread is ``cycle_thread.CycleThread``.
"""

from __future__ import annotations

import math
import threading
import time
from collections import Counter, deque
from dataclasses import dataclass
from typing import Callable

from ..runtime.plant_state import PlantState
from ..runtime.stats import LoopStats
from ..runtime.supervisor import SAFE_COMMAND, PlantSupervisor
from . import cia402
from .bus_lifecycle import BridgeError, BusLifecycle
from .slave_config import SlaveConfig
from .transport import OP, AlStatus, ProcessDataLengthError, Transport, TransportError


@dataclass(frozen=True)
class BridgeParams:
    rate_hz: float = 1000.0
    command_mode: str = 'torque'              # 'torque' (CST) | 'velocity' (CSV)
    stiffness: float = 252.0                  # K [Nm/rad]
    transmission_ratio: float = 38.1          # n
    slave_position: int = 0
    # the supervisor's (runtime/supervisor.py; parameters watchdog.timeout, safety.*)
    watchdog_timeout: float = 0.05            # older command -> stale -> safe state [s]
    max_torque: float = math.inf              # |tau_m| [Nm, output side]
    max_velocity: float = math.inf            # |w_ref| [rad/s, output side]
    max_deflection: float = math.inf          # |th_e - th_m| [rad] -> safe state
    max_torque_rate: float = math.inf         # |d tau_m / dt| [Nm/s]
    wkc_miss_limit: int = 3                   # consecutive misses -> safe state
    al_check_period_s: float = 0.1            # AL status probe period
    enable_timeout_s: float = 0.5             # enable request -> OPERATION_ENABLED
    recovery_min_interval_s: float = 0.5      # rate limit between recovery attempts
    recovery_max_attempts: int = 6            # then give up until the next enable
    reconfigure_attempts: int = 2             # attempts before a full re-initialisation
    exchange_timeout_s: float = 0.0008        # process-data receive timeout
    op_timeout_s: float = 2.0                 # SAFE-OP -> OP during bring-up/recovery
    enable_ramp_s: float = 0.2                # command limit ramps 0 -> full after enable
    bring_up_attempts: int = 3                # bus errors / size mismatch -> try again

    def __post_init__(self):
        if self.command_mode not in cia402.MODE_FOR_COMMAND:
            raise ValueError(f'command_mode: expected torque|velocity, got {self.command_mode!r}')
        for name in ('rate_hz', 'stiffness', 'transmission_ratio', 'watchdog_timeout',
                     'al_check_period_s', 'enable_timeout_s', 'max_torque',
                     'max_velocity', 'max_deflection', 'max_torque_rate',
                     'exchange_timeout_s', 'op_timeout_s'):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and v > 0) or math.isnan(v):
                raise ValueError(f'{name}: must be > 0, got {v!r}')
        if not self.enable_ramp_s >= 0:
            raise ValueError('enable_ramp_s: must be >= 0')
        if self.recovery_min_interval_s < 0:
            raise ValueError('recovery_min_interval_s: must be >= 0')
        if min(int(self.wkc_miss_limit), int(self.recovery_max_attempts),
               int(self.bring_up_attempts)) < 1:
            raise ValueError('wkc_miss_limit, recovery_max_attempts and bring_up_attempts '
                             'must be >= 1')


@dataclass(frozen=True)
class PlantSample(PlantState):
    """One cycle's measurement, output side: the plant/state sample plus the drive's
    status."""

    statusword: int
    drive_state: str
    enabled: bool


class EthercatBridge(BusLifecycle):
    """Cyclic bridge between the plant contract and one CiA 402 slave."""

    def __init__(self, transport: Transport, slave: SlaveConfig, params: BridgeParams,
                 *, clock: Callable[[], float] = time.monotonic,
                 stamp_clock: Callable[[], int] = time.time_ns,
                 log: Callable[[str], None] | None = None):
        self.t = transport
        self.slave = slave
        self.p = params
        self.clock = clock
        self.stamp_clock = stamp_clock
        self.log = log or (lambda msg: None)
        self.outputs = slave.outputs
        self.inputs = slave.inputs
        self.pos = params.slave_position
        self.mode = cia402.MODE_FOR_COMMAND[params.command_mode]
        if params.command_mode == 'torque' and 'effort' not in self.outputs.by_interface:
            raise BridgeError('torque command mode needs an rpdo effort channel (0x6071)')
        if params.command_mode == 'velocity' and 'velocity' not in self.outputs.by_interface:
            raise BridgeError('velocity command mode needs an rpdo velocity channel (0x60FF)')
        if slave.output_watchdog and slave.sm_watchdog_ms < 3e3 / params.rate_hz:
            raise BridgeError(f'sm_watchdog_ms {slave.sm_watchdog_ms:g} is shorter than 3 '
                              f'cycles at {params.rate_hz:g} Hz: the slave would trip')
        self.psm = cia402.PowerStateMachine()
        self._lock = threading.RLock()
        # command (written by the ROS side)
        self._command: float | None = None
        self._command_time = -math.inf
        # safety: the shared supervisor; the drive starts disabled (enable only on request)
        self.trips: Counter = Counter()   # latches by reason (bus events: every one)
        self.supervisor = PlantSupervisor(
            self, command_mode=params.command_mode, period_s=1.0 / params.rate_hz,
            watchdog_timeout=params.watchdog_timeout, max_deflection=params.max_deflection,
            max_torque=params.max_torque, max_velocity=params.max_velocity,
            max_torque_rate=params.max_torque_rate, enabled=False, lock=self._lock,
            log_error=lambda m: self.log(m), clock_ns=lambda: int(self.clock() * 1e9),
            on_latch=lambda reason: self.trips.update([reason.split(':')[0]]))
        self._idle_reason = 'not enabled yet'
        self._enable_time = -math.inf
        self._resetting_fault = False
        self._oe_since: float | None = None   # first cycle with the drive enabled
        # bus
        self.phase = 'down'               # down | operational | recovering | failed
        self.recovery_reason = ''
        self.recovery_attempts = 0
        self.recoveries: Counter = Counter()
        self.last_recovery_error = ''
        self._last_attempt = -math.inf
        self.al = AlStatus(0, False, 0, False)
        self._last_al_check = -math.inf
        self._al_unreachable = 0
        # measurement
        self.stats = LoopStats(1.0 / params.rate_hz, window=120_000)
        self.exchange_times: deque[float] = deque(maxlen=120_000)
        self.cycles = 0
        self.wkc_misses = 0
        self.wkc_consecutive = 0
        self.length_errors = 0
        self.old_commands = 0             # refused: answers to states older than the timeout
        self.statusword = 0
        self.last_sample: PlantSample | None = None
        self._last_th_e: tuple[float, float] | None = None
        self.applied_command = 0.0

    # ---------------------------------------------------------------- supervisor
    # the plant interface of PlantSupervisor: the next output image carries the safe
    # command and "disable voltage" once the supervisor is safe; nothing to do at once
    def safe_state(self) -> None:
        pass

    def enable(self) -> None:
        pass

    @property
    def want_enabled(self) -> bool:
        return not self.supervisor.safe

    @property
    def latched(self) -> bool:
        """The drive is held disabled: a latched reason, or not enabled (on request or
        not yet)."""
        return self.supervisor.safe

    @property
    def trip_reason(self) -> str:
        return self.supervisor.latched or ('' if self.supervisor.enabled
                                           else self._idle_reason)

    @property
    def command_timeout_s(self) -> float:
        return self.supervisor.watchdog_timeout

    # ---------------------------------------------------------------- ROS-side API
    def set_command(self, value: float, now: float | None = None,
                    stamp_ns: int | None = None) -> bool:
        """Latest controller command (output side); non-finite values are refused, and so
        is a command whose ``stamp_ns`` (the state it answers, ``stamp_clock`` time) is
        older than ``watchdog.timeout``: a backlog must never be applied as fresh, and
        the command watchdog (arrival time) then trips if nothing fresher comes."""
        value = float(value)
        if not math.isfinite(value):
            return False
        if stamp_ns is not None and \
                (self.stamp_clock() - stamp_ns) * 1e-9 > self.command_timeout_s:
            self.old_commands += 1
            return False
        with self._lock:
            self._command = value
            self._command_time = self.clock() if now is None else now
        return True

    def set_enabled(self, enable: bool) -> tuple[bool, str]:
        """Explicit enable (clears the latch) or disable. Returns (success, message)."""
        with self._lock:
            if not enable:
                self._idle_reason = 'disabled on request'
                if self.supervisor.enabled:
                    self.log('safe state: disabled on request')
                self.supervisor.disable()
                return True, 'disabled'
            if self.phase == 'failed':
                self.phase = 'recovering'
                self.recovery_attempts = 0
                self._last_attempt = -math.inf
                return False, 'bus recovery had given up; retrying now, enable again once OP'
            if self.phase != 'operational':
                return False, f'bus not operational ({self.phase}: {self.recovery_reason})'
            if not self.al.reachable or self.al.state != OP or self.al.error:
                return False, f'slave AL state {self.al.describe()}'
            self.supervisor.enable()
            self._enable_time = self.clock()
            self._resetting_fault = cia402.is_fault(cia402.decode_statusword(self.statusword))
            if self._resetting_fault:
                self.psm.request_fault_reset()
            return True, 'enabling drive' + (' (resetting drive fault)'
                                             if self._resetting_fault else '')

    def estop(self) -> None:
        self.trip('estop')

    def trip(self, reason: str) -> None:
        """Latch the safe state (the supervisor's latch); a trip while latched already
        is counted too: a bus that keeps failing says so in ``trips``."""
        with self._lock:
            if not self.supervisor.latch(reason):
                self.trips[reason.split(':')[0]] += 1

    # ---------------------------------------------------------------- the cycle
    def _command_for_cycle(self, now: float, drive_state) -> float:
        """Standalone: the latest ``set_command`` value through the supervisor (its
        watchdog armed from enable on), then the drive gate and the enable ramp."""
        sup = self.supervisor
        if sup.safe:
            return self._gate(now, drive_state, sup.command(None))
        newest = max(self._command_time, self._enable_time)
        if not sup.watchdog(int(now * 1e9), int(newest * 1e9)):
            return self._gate(now, drive_state, sup.command(None))
        if self._command is None or \
                self._command_time < self._enable_time - self.command_timeout_s:
            return self._gate(now, drive_state, sup.command(None))
        return self._gate(now, drive_state, sup.command(self._command))

    def _gate(self, now: float, drive_state, applied: float) -> float:
        """The supervisor's applied command as the drive gets it: zero until the drive is
        OPERATION ENABLED, then within a limit that ramps from 0 to safety.max_torque
        (max_velocity) over ``enable_ramp_s`` (no jolt at the pedal)."""
        sup = self.supervisor
        if sup.safe or drive_state is not cia402.DriveState.OPERATION_ENABLED:
            self._oe_since = None
            sup.last_applied = SAFE_COMMAND
            return SAFE_COMMAND
        if self._oe_since is None:
            self._oe_since = now
        if self.p.enable_ramp_s > 0:
            limit = sup.max_torque if self.p.command_mode == 'torque' else sup.max_velocity
            limit *= min(1.0, (now - self._oe_since) / self.p.enable_ramp_s)
            applied = max(-limit, min(limit, applied))
            sup.last_applied = applied   # the rate clamp continues from what was sent
        return applied

    def _build_outputs(self, now: float, applied: float | None = None) -> bytes:
        drive_state = cia402.decode_statusword(self.statusword)
        with self._lock:
            if not cia402.is_fault(drive_state):
                self._resetting_fault = False
            elif not self.latched and not (self._resetting_fault and now - self._enable_time
                                           <= self.p.enable_timeout_s):
                self.trip(f'drive_fault: statusword 0x{self.statusword:04X}')
            if not self.latched and \
                    drive_state is not cia402.DriveState.OPERATION_ENABLED and \
                    now - self._enable_time > self.p.enable_timeout_s:
                self.trip(f'enable_timeout: drive {drive_state.value}')
            if self.latched and self.slave.auto_fault_reset and \
                    drive_state is cia402.DriveState.FAULT and not self.psm.reset_pending:
                self.psm.request_fault_reset()
            command = self._command_for_cycle(now, drive_state) if applied is None else \
                self._gate(now, drive_state, applied)
            want = not self.latched
        cw = self.psm.controlword(self.statusword, want)
        self.applied_command = command
        n = self.p.transmission_ratio
        values = {'control_word': cw, 'mode_of_operation': self.mode}
        if 'effort' in self.outputs.by_interface:
            values['effort'] = command / n if self.p.command_mode == 'torque' else 0.0
        if 'velocity' in self.outputs.by_interface:
            values['velocity'] = command * n if self.p.command_mode == 'velocity' else 0.0
        return self.outputs.pack(values)

    def _decode(self, raw: bytes, stamp_ns: int, now: float) -> PlantSample:
        v = self.inputs.unpack(raw)
        n, K = self.p.transmission_ratio, self.p.stiffness
        self.statusword = int(v['status_word'])
        th_m = v['position'] / n
        w_m = v['velocity'] / n
        if 'spring_deflection' in v:
            deflection = v['spring_deflection']
            th_e = th_m + deflection
        else:
            th_e = v['end_effector_position']
            deflection = th_e - th_m
        if self._last_th_e is not None and now > self._last_th_e[1]:
            w_e = (th_e - self._last_th_e[0]) / (now - self._last_th_e[1])
        else:
            w_e = 0.0
        self._last_th_e = (th_e, now)
        if 'effort' in v:
            tau_m = v['effort'] * n
        else:
            tau_m = self.applied_command if self.p.command_mode == 'torque' else 0.0
        state = cia402.decode_statusword(self.statusword)
        self.supervisor.check_deflection(th_m, th_e)
        return PlantSample(stamp_ns, th_m, th_e, w_m, w_e, tau_m, K * deflection,
                           self.statusword, state.value,
                           state is cia402.DriveState.OPERATION_ENABLED)

    def _begin_cycle(self) -> float | None:
        """Cycle bookkeeping; None when the bus is not operational (a recovery step ran)."""
        now = self.clock()
        if self.phase == 'operational':
            self.stats.tick(int(now * 1e9))
        self.cycles += 1
        if self.phase != 'operational':
            self._recovery_step(now)
            return None
        return now

    def _write(self, now: float, applied: float | None = None) -> bool:
        try:
            image = self._build_outputs(now, applied)
            self.t.write_outputs(self.pos, image)
        except ProcessDataLengthError as exc:
            self.length_errors += 1
            self.trip(f'length_error: {exc}')
            return False
        return True

    def step(self) -> PlantSample | None:
        """One standalone cycle (write the latest command -> exchange -> read). Returns
        the new sample, or None when there is none this cycle."""
        now = self._begin_cycle()
        if now is None or not self._write(now):
            return None
        return self._exchange_and_read(now)

    def read_cycle(self) -> PlantSample | None:
        """The composed cycle's read: exchange (it sends the image of the last
        ``write_cycle``) and decode. None: no sample this cycle (bus down, WKC miss)."""
        now = self._begin_cycle()
        if now is None:
            return None
        return self._exchange_and_read(now)

    def write_cycle(self, applied: float) -> None:
        """The composed cycle's write: ``applied`` (the supervisor's, output side) into the
        output image; the next ``read_cycle`` sends it."""
        if self.phase == 'operational':
            self._write(self.clock(), applied)

    def _exchange_and_read(self, now: float) -> PlantSample | None:
        t0 = time.perf_counter()
        stamp_ns = self.stamp_clock()
        try:
            wkc = self.t.exchange(self.p.exchange_timeout_s)
        except TransportError as exc:
            wkc = -1
            self.log(f'exchange failed: {exc}')
        self.exchange_times.append(time.perf_counter() - t0)
        sample = None
        if wkc < self.t.expected_wkc:
            self.wkc_misses += 1
            self.wkc_consecutive += 1
            if self.wkc_consecutive >= self.p.wkc_miss_limit:
                self.trip(f'wkc_loss: {self.wkc_consecutive} consecutive misses '
                          f'(last {wkc} < {self.t.expected_wkc})')
                self._start_recovery('wkc_loss')
                return None
        else:
            self.wkc_consecutive = 0
            try:
                sample = self._decode(self.t.read_inputs(self.pos), stamp_ns, now)
            except ValueError as exc:
                self.length_errors += 1
                self.trip(f'length_error: {exc}')
                return None
            self.last_sample = sample
        if now - self._last_al_check >= self.p.al_check_period_s:
            self._last_al_check = now
            self.al = self.t.al_status(self.pos)
            bad = not self.al.reachable or self.al.state != OP or self.al.error
            # an unanswered probe alone is a lost frame (the WKC check covers a dead
            # link); a second one in a row, or any answered state != OP, trips
            self._al_unreachable = (self._al_unreachable + 1) if not self.al.reachable else 0
            if bad and (self.al.reachable or self._al_unreachable >= 2):
                self.trip(f'al_state: {self.al.describe()}')
                self._start_recovery(f'al_state {self.al.describe()}')
                return sample
        return sample

    # ---------------------------------------------------------------- reporting
    def period_summary(self) -> dict:
        """The cycle's period statistics (operational cycles), ``period_*`` keys."""
        sm = self.stats.summary()
        out = {'period_n': len(self.stats.periods), 'period_late': sm['late_cycles']}
        for key, name in (('rate_hz', 'period_rate_hz'), ('period_p50_ms', 'period_p50_ms'),
                          ('period_p99_ms', 'period_p99_ms'),
                          ('period_max_ms', 'period_max_ms')):
            if key in sm:
                out[name] = sm[key]
        return out

    def snapshot(self) -> dict:
        ex = sorted(self.exchange_times)
        out = {
            'phase': self.phase, **self.supervisor.report(),
            'drive_held_disabled': self.latched, 'trip_reason': self.trip_reason,
            'want_enabled': self.want_enabled,
            'drive_state': cia402.decode_statusword(self.statusword).value,
            'statusword': f'0x{self.statusword:04X}',
            'al_state': self.al.describe(), 'cycles': self.cycles,
            'wkc_misses': self.wkc_misses, 'wkc_expected': self.t.expected_wkc,
            'trips': dict(self.trips), 'recoveries': dict(self.recoveries),
            'recovery_attempts': self.recovery_attempts,
            'last_recovery_error': self.last_recovery_error,
            'length_errors': self.length_errors, 'old_commands': self.old_commands,
            'saturated_commands': self.outputs.stats.saturated,
            'non_finite_commands': self.outputs.stats.non_finite,
        }
        out.update(self.period_summary())
        if ex:
            out['exchange_p50_ms'] = 1e3 * ex[len(ex) // 2]
            out['exchange_p99_ms'] = 1e3 * ex[min(len(ex) - 1, int(0.99 * len(ex)))]
        return out
