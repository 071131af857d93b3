"""Run-time passivity and fidelity monitor (issue 14), ROS-free, one call per sample.

An optional layer of the VSIC step: :class:`MonitoredController` wraps a
:class:`~sea_vsic_ros.core.controller.VSICController` with the same ``step(th_m, th_e,
tau_d)`` signature, so every loop that steps the core (the three-process node, the
composed loop, ``ClosedLoop``) gets the layer by wrapping the controller once.

Sign convention (the human port, thesis Z = tau_s / (s th_e))
-------------------------------------------------------------
The power flowing from the human (environment) INTO the pedal is ``P = tau_s w_e``
with ``tau_s = K (th_e - th_m)`` the measured spring torque and ``w_e = d th_e/dt``: a
positive Kvir (tau_s = Kvir th_e) stores energy 1/2 Kvir th_e^2 >= 0. The device is
passive at the port iff the observed energy never goes below its initial value
(``E0 = passivity_observer.initial_energy``, the energy the device may return).

Energy observer (Hannaford & Ryu, IEEE T-RO 18(1) 2002), from measured signals only::

    E[k] = E[k-1] + 1/2 (tau_s[k] + tau_s[k-1]) (th_e[k] - th_e[k-1]),   E[0] = E0

(the trapezoidal form of sum(tau_s w_e Ts): exact for a pure spring, so a lossless
stiffness and the encoder's own noise on th_e telescope instead of drifting).

Passivity controller (``passivity_observer.mode: control``): it keeps E[k] >= F, a
floor that is 0 (the papers' PC) until the port has generated energy. The sample's
deficit F - E[k] is dissipated by a variable CONDUCTANCE added to the motor velocity
reference, the admittance-type PC of Hannaford & Ryu (2002; Ryu, Kwon & Hannaford,
IEEE T-RA 20(2) 2004)::

    beta[k] = min((F - E[k]) / (Ts tau_s[k]^2), max_conductance)   (beta tau_s^2 Ts = F - E)
    w_ref'  = w_ref + beta[k] tau_s[k]

i.e. the motor yields to the spring torque and absorbs the energy at the spring. The
core's step takes tau_d, not w_ref, so the term enters through the reference:
``tau_d' = tau_d - (beta / b0) tau_s`` with ``b0`` the instantaneous gain of C_t(z)
(w_ref = C_t(tau_s - tau_d)); it is the same for P, PI and lead-lag C_t and for both
command modes. Why not the impedance-type PC (a damping alpha w_e added to tau_d): in
VSIC that damping reaches the port only through the torque loop, and an unfiltered
damper on the reference is itself non-passive (thesis Cor. 5.4 with wa -> inf, bound
-> 0); in the simulator it made growing oscillations grow faster (docs/monitor.md).

Dissipative margin and hold (why the response decays, not only stays bounded): with
F = 0 a non-passive loop coupled with a lossless environment circles at E = 0 (the
energy shuttles, the PC only stops its growth). So a sample with E < F ARMS the PC
for ``passivity_observer.hold_time`` after its latest action; while armed the floor
follows the energy up, F <- max(F, E - E_ret) (``passivity_observer.return_energy``),
so every swing that gives back more than E_ret of what the port absorbed is cut, and
the oscillation's energy ends in the actuator. Disarmed, F stays where it is. A set that
never generates (E >= 0 throughout) never arms: its reference is passed through bit
for bit. F is the energy the PC has made the port keep: E - F >= 0 is what the pedal
may still return.

Energy balance: with tau_s = K (th_e - th_m), each trapezoid of the observer splits
exactly into the SEA spring's stored energy and the energy into the actuator::

    E[k] - E0 = (1/2 tau_s[k]^2 - 1/2 tau_s[0]^2) / K + E_act[k],
    E_act[k] = sum 1/2 (tau_s[j] + tau_s[j-1]) (th_m[j] - th_m[j-1])

(``actuator_energy``: where the motor's damping, the controller and the PC dissipate);
the simulator checks E and E_act against its true state. ``pc_energy`` =
sum(beta tau_s^2 Ts) is what the PC COMMANDED, more than the loop realises.

Oscillation detector: tau_s and th_e are band-passed (2nd-order high-pass at
``oscillation.cutoff``) and their mean square is averaged over ``oscillation.window``;
an RMS above ``oscillation.torque_threshold`` / ``oscillation.angle_threshold`` held for
``oscillation.sustain`` s is an alarm. The dominant frequency is estimated from the
zero-crossing rate of the band-passed signal. Reaction ``oscillation.reaction``: warn
(flag only) or safe_state (a latched zero command, as the core's deflection limit).

Rendered impedance (fidelity): recursive least squares with forgetting factor
``fidelity.forgetting`` (window ~ Ts / (1 - lambda)) of::

    L tau_s = Kvir L th_e + Bvir s L th_e + Mvir s^2 L th_e

where L is a 2nd-order low-pass at ``fidelity.cutoff`` (state-variable filter, the
same exact ZOH discretisation for both signals), so no raw derivative of a quantised
encoder is taken. Covariance windup (at rest, or of a direction the motion does not
excite) is prevented by capping each variance at its initial value.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Mapping

from .. import param_schema as _schema
from ..config import ConfigError
from .controller import ControllerOutput

__all__ = ['MonitorParams', 'EnergyObserver', 'OscillationDetector', 'RenderedImpedanceRLS',
           'RuntimeMonitor', 'MonitoredController', 'MODES', 'REACTIONS']

MODES = ('off', 'monitor', 'control')
REACTIONS = ('warn', 'safe_state')


def _num(name, v, lo=None, hi=None, lo_open=False):
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        raise ConfigError(f'{name}: must be a finite number, got {v!r}')
    if lo is not None and (v < lo or (lo_open and v == lo)):
        raise ConfigError(f'{name}: must be {">" if lo_open else ">="} {lo:g}, got {v!r}')
    if hi is not None and v > hi:
        raise ConfigError(f'{name}: must be <= {hi:g}, got {v!r}')
    return float(v)


@dataclass(frozen=True)
class MonitorParams:
    """Monitor settings (flat names in ``FLAT_NAMES``)."""

    mode: str = 'off'                  # off | monitor | control
    initial_energy: float = 0.0        # E0 [J]
    max_conductance: float = 1.0       # beta_max [rad/(s Nm)]
    return_energy: float = 0.0         # E_ret: what an armed PC lets the port give back [J]
    hold_time: float = 0.5             # T_hold: armed this long after the PC's last action [s]
    osc_reaction: str = 'warn'         # warn | safe_state
    osc_cutoff: float = 60.0           # high-pass corner of the detector [rad/s]
    osc_window: float = 0.1            # mean-square averaging time [s]
    osc_sustain: float = 0.2           # RMS above threshold this long = alarm [s]
    osc_torque_threshold: float = 0.5  # RMS of band-passed tau_s [Nm]
    osc_angle_threshold: float = 0.005  # RMS of band-passed th_e [rad]
    rls_forgetting: float = 0.995      # lambda (window Ts / (1 - lambda))
    rls_cutoff: float = 100.0          # L(s) corner [rad/s]

    #: flat name -> field (parameters.yaml ``fields: MonitorParams``)
    FLAT_NAMES = _schema.fields('MonitorParams')

    def __post_init__(self):
        if self.mode not in MODES:
            raise ConfigError(f'passivity_observer.mode: one of {", ".join(MODES)}, '
                              f'got {self.mode!r}')
        if self.osc_reaction not in REACTIONS:
            raise ConfigError(f'oscillation.reaction: one of {", ".join(REACTIONS)}, '
                              f'got {self.osc_reaction!r}')
        flat = {a: f for f, a in self.FLAT_NAMES.items()}
        _num(flat['initial_energy'], self.initial_energy, 0.0)
        _num(flat['max_conductance'], self.max_conductance, 0.0)
        _num(flat['return_energy'], self.return_energy, 0.0)
        _num(flat['hold_time'], self.hold_time, 0.0)
        for a in ('osc_cutoff', 'osc_window', 'osc_torque_threshold',
                  'osc_angle_threshold', 'rls_cutoff'):
            _num(flat[a], getattr(self, a), 0.0, lo_open=True)
        _num(flat['osc_sustain'], self.osc_sustain, 0.0)
        _num(flat['rls_forgetting'], self.rls_forgetting, 0.5, 1.0)

    @classmethod
    def from_flat(cls, flat: Mapping[str, Any]) -> 'MonitorParams':
        kw = {}
        for k, a in cls.FLAT_NAMES.items():
            if k in flat:
                v = flat[k]
                kw[a] = float(v) if isinstance(v, int) and not isinstance(v, bool) else v
        return cls(**kw)

    def to_flat(self) -> dict:
        return {k: getattr(self, a) for k, a in self.FLAT_NAMES.items()}


class EnergyObserver:
    """E[k] at the human port (trapezoidal sum of tau_s dth_e), with min and events."""

    __slots__ = ('E0', 'energy', 'minimum', 'events', 'first_event_sample',
                 'last_event_sample', '_tau', '_th', '_started', '_negative')

    def __init__(self, initial_energy: float = 0.0):
        self.E0 = float(initial_energy)
        self.reset()

    def reset(self, initial_energy: float | None = None) -> None:
        if initial_energy is not None:
            self.E0 = float(initial_energy)
        self.energy = self.E0
        self.minimum = self.E0
        self.events = 0                  # negative excursions (generation events)
        self.first_event_sample = -1     # sample index of the first onset, -1 = none
        self.last_event_sample = -1      # sample index of the latest onset, -1 = none
        self._tau = 0.0
        self._th = 0.0
        self._started = False
        self._negative = False

    def update(self, tau_s: float, th_e: float, k: int) -> float:
        """Add the sample (tau_s, th_e) (sample index k); returns dth = th_e - th_e[k-1]."""
        if not self._started:
            self._started = True
            self._tau = tau_s
            self._th = th_e
            return 0.0
        dth = th_e - self._th
        e = self.energy + 0.5 * (tau_s + self._tau) * dth
        self.energy = e
        self._tau = tau_s
        self._th = th_e
        if e < self.minimum:
            self.minimum = e
        if e < 0.0:
            if not self._negative:
                self._negative = True
                if not self.events:
                    self.first_event_sample = k
                self.events += 1
                self.last_event_sample = k
        else:
            self._negative = False
        return dth


class OscillationDetector:
    """Sustained band-passed RMS of tau_s or th_e above its threshold -> alarm.

    Each signal: 2nd-order high-pass (two cascaded backward-Euler 1st-order sections at
    ``cutoff``), then an exponential mean square over ``window``; the zero-crossing rate
    of the band-passed tau_s (same averaging) gives the dominant frequency.
    """

    __slots__ = ('Ts', 'a', 'c', 'tau_thr2', 'th_thr2', 'sustain_n', 'above', 'alarms',
                 'alarm', 'last_alarm_sample', '_started', 'x1', 'y1', 'z1', 'ms', 'zc',
                 'u1', 'v1', 'w1', 'ns')

    def __init__(self, p: MonitorParams, Ts: float):
        self.Ts = Ts
        self.a = 1.0 / (1.0 + p.osc_cutoff * Ts)       # backward-Euler high-pass pole
        self.c = 1.0 - math.exp(-Ts / p.osc_window)
        self.tau_thr2 = p.osc_torque_threshold ** 2
        self.th_thr2 = p.osc_angle_threshold ** 2
        self.sustain_n = max(1, int(round(p.osc_sustain / Ts)))
        self.reset()

    def reset(self):
        self.above = 0
        self.alarms = 0
        self.alarm = False
        self.last_alarm_sample = -1
        self._started = False
        self.x1 = self.y1 = self.z1 = self.ms = self.zc = 0.0    # tau_s chain
        self.u1 = self.v1 = self.w1 = self.ns = 0.0              # th_e chain

    def update(self, tau_s: float, th_e: float, k: int) -> bool:
        if not self._started:          # start the high-passes at the first sample, not 0
            self._started = True
            self.x1 = tau_s
            self.u1 = th_e
        a = self.a
        c = self.c
        y = a * (self.y1 + tau_s - self.x1)
        z = a * (self.z1 + y - self.y1)
        if (z > 0.0) != (self.z1 > 0.0):
            self.zc += c * (1.0 - self.zc)
        else:
            self.zc -= c * self.zc
        mt = self.ms + c * (z * z - self.ms)
        self.ms = mt
        self.x1 = tau_s
        self.y1 = y
        self.z1 = z
        v = a * (self.v1 + th_e - self.u1)
        w = a * (self.w1 + v - self.v1)
        me = self.ns + c * (w * w - self.ns)
        self.ns = me
        self.u1 = th_e
        self.v1 = v
        self.w1 = w
        if mt > self.tau_thr2 or me > self.th_thr2:
            self.above += 1
            if self.above >= self.sustain_n and not self.alarm:
                self.alarm = True
                self.alarms += 1
                self.last_alarm_sample = k
        elif self.above:
            self.above = 0
            self.alarm = False
        return self.alarm

    @property
    def torque_rms(self) -> float:
        return math.sqrt(self.ms)

    @property
    def angle_rms(self) -> float:
        return math.sqrt(self.ns)

    @property
    def frequency(self) -> float:
        """Dominant frequency of the band-passed tau_s [rad/s] (zero-crossing rate)."""
        return math.pi * self.zc / self.Ts


class RenderedImpedanceRLS:
    """RLS estimate of (Kvir, Bvir, Mvir) from tau_s and th_e (see module docstring).

    Plain float attributes and no per-sample allocation: this runs in the control step.
    """

    P0 = 1.0e4
    SCALE_FREQUENCY = 10.0      # [rad/s]
    __slots__ = ('_phi', '_gam', 'wf', '_w2', '_iw', '_iw2', '_c2', 'lam', '_il',
                 'p00', 'p01', 'p02', 'p11', 'p12', 'p22', 't0', 't1', 't2',
                 'y', 'yd', 'z', 'zd', '_started', 'updates')

    def __init__(self, forgetting: float, cutoff: float, Ts: float):
        import numpy as np
        from .plant_model import zoh
        wf = float(cutoff)
        zeta = 1.0                    # critically damped: no ringing of the regressors
        A = np.array([[0.0, 1.0], [-wf * wf, -2.0 * zeta * wf]])
        B = np.array([[0.0], [wf * wf]])
        Phi, Gam = zoh(A, B, Ts)
        self._phi = tuple(float(v) for v in Phi.ravel())
        self._gam = (float(Gam[0, 0]), float(Gam[1, 0]))
        self.wf = wf
        self._w2 = wf * wf
        # regressors scaled to the same size at a person's pedal motion (~1.5 Hz), so
        # that the three directions of P are informed at comparable rates
        ws = self.SCALE_FREQUENCY
        self._iw = 1.0 / ws
        self._iw2 = 1.0 / (ws * ws)
        self._c2 = 2.0 * zeta * wf
        self.lam = float(forgetting)
        self._il = 1.0 / self.lam
        self.reset()

    def reset(self):
        p = self.P0
        # symmetric P of the scaled regressors (y, yd / ws, ydd / ws^2)
        self.p00 = self.p11 = self.p22 = p
        self.p01 = self.p02 = self.p12 = 0.0
        self.t0 = self.t1 = self.t2 = 0.0      # theta (scaled)
        self.y = self.yd = 0.0                 # L th_e state
        self.z = self.zd = 0.0                 # L tau_s state
        self._started = False
        self.updates = 0

    def update(self, tau_s: float, th_e: float) -> None:
        if not self._started:                  # start the filters at rest on the sample
            self._started = True
            self.y = th_e
            self.z = tau_s
            return
        y = self.y
        yd = self.yd
        # regression at the current filter states (same instant for both signals)
        f1 = yd * self._iw
        f2 = (self._w2 * (th_e - y) - self._c2 * yd) * self._iw2
        a00 = self.p00
        a01 = self.p01
        a02 = self.p02
        a11 = self.p11
        a12 = self.p12
        a22 = self.p22
        q0 = a00 * y + a01 * f1 + a02 * f2
        q1 = a01 * y + a11 * f1 + a12 * f2
        q2 = a02 * y + a12 * f1 + a22 * f2
        iden = 1.0 / (self.lam + y * q0 + f1 * q1 + f2 * q2)
        k0 = q0 * iden
        k1 = q1 * iden
        k2 = q2 * iden
        err = self.z - (self.t0 * y + self.t1 * f1 + self.t2 * f2)
        self.t0 += k0 * err
        self.t1 += k1 * err
        self.t2 += k2 * err
        a00 -= k0 * q0
        a11 -= k1 * q1
        a22 -= k2 * q2
        il = self._il
        a00 *= il
        a11 *= il
        a22 *= il
        a01 = (a01 - k0 * q1) * il
        a02 = (a02 - k0 * q2) * il
        a12 = (a12 - k1 * q2) * il
        pmax = self.P0
        if a00 > pmax or a11 > pmax or a22 > pmax:
            # a direction without excitation winds up under forgetting: P <- D P D with
            # D = diag(min(1, sqrt(P0 / p_ii))) caps its variance at P0 and keeps P
            # positive definite, while the excited directions keep forgetting
            d0 = math.sqrt(pmax / a00) if a00 > pmax else 1.0
            d1 = math.sqrt(pmax / a11) if a11 > pmax else 1.0
            d2 = math.sqrt(pmax / a22) if a22 > pmax else 1.0
            a00 *= d0 * d0
            a11 *= d1 * d1
            a22 *= d2 * d2
            a01 *= d0 * d1
            a02 *= d0 * d2
            a12 *= d1 * d2
        self.p00 = a00
        self.p01 = a01
        self.p02 = a02
        self.p11 = a11
        self.p12 = a12
        self.p22 = a22
        # advance both filters to the next sample (exact ZOH of L)
        p00, p01, p10, p11 = self._phi
        g0, g1 = self._gam
        self.y = p00 * y + p01 * yd + g0 * th_e
        self.yd = p10 * y + p11 * yd + g1 * th_e
        z = self.z
        zd = self.zd
        self.z = p00 * z + p01 * zd + g0 * tau_s
        self.zd = p10 * z + p11 * zd + g1 * tau_s
        self.updates += 1

    @property
    def estimate(self) -> dict:
        """{'stiffness': Kvir [Nm/rad], 'damping': Bvir [Nms/rad], 'mass': Mvir [kg m^2]}"""
        return {'stiffness': self.t0, 'damping': self.t1 * self._iw,
                'mass': self.t2 * self._iw2}


class RuntimeMonitor:
    """Observer + passivity controller + oscillation detector + RLS for one port.

    ``pre(th_m, th_e, tau_d) -> tau_d'`` once per sample before the controller step.
    """

    def __init__(self, params: MonitorParams, sample_period: float, stiffness: float,
                 torque_gain: float):
        if not isinstance(params, MonitorParams):
            raise ConfigError(f'params must be MonitorParams, got {type(params).__name__}')
        self.sample_period = _num('sample_period', sample_period, 0.0, lo_open=True)
        self.K = _num('stiffness', stiffness, 0.0, lo_open=True)
        self.b0 = _num('torque_gain', torque_gain)
        self.observer = EnergyObserver(params.initial_energy)
        self._configure(params)
        self.k = 0
        self.pc_energy = 0.0       # commanded dissipation sum(beta tau_s^2 Ts) [J]
        self.pc_conductance = 0.0  # beta of the latest sample [rad/(s Nm)]
        self.pc_active = 0         # samples with beta > 0
        self.pc_saturated = 0      # samples with beta = max_conductance
        self.pc_floor = 0.0        # F: the PC keeps E >= F (0 until a generation event) [J]
        self.pc_armed_until = -1   # last sample index of the armed hold, -1 = never armed
        self.actuator_energy = 0.0  # E_act = sum 1/2 (tau_s[k] + tau_s[k-1]) dth_m [J]
        self.spring_energy0 = 0.0  # 1/2 tau_s^2 / K at the first observed sample [J]
        self._th_m = 0.0
        self._tau = 0.0
        self.skipped = 0           # non-finite samples not observed
        self.latched: str | None = None

    _OSC = ('osc_cutoff', 'osc_window', 'osc_sustain', 'osc_torque_threshold',
            'osc_angle_threshold')
    _RLS = ('rls_forgetting', 'rls_cutoff')

    def _configure(self, p: MonitorParams, old: MonitorParams | None = None):
        Ts = self.sample_period
        self.params = p
        self.active = p.mode != 'off'
        self.control = p.mode == 'control'
        self.safe_reaction = p.osc_reaction == 'safe_state'
        self._bmax = p.max_conductance
        self._eret = p.return_energy
        self._hold_n = int(round(p.hold_time / Ts))
        if old is None or any(getattr(p, a) != getattr(old, a) for a in self._OSC):
            self.oscillation = OscillationDetector(p, Ts)
        if old is None or any(getattr(p, a) != getattr(old, a) for a in self._RLS):
            self.rls = RenderedImpedanceRLS(p.rls_forgetting, p.rls_cutoff, Ts)

    def reconfigure(self, params: MonitorParams) -> None:
        """New settings. The observer's energy is kept (a new initial_energy applies at
        the next reset); the detector / the RLS restart only when their own settings
        change."""
        if not isinstance(params, MonitorParams):
            raise ConfigError(f'params must be MonitorParams, got {type(params).__name__}')
        old = self.params
        self._configure(params, old)
        self.observer.E0 = params.initial_energy

    def reset(self, energy: float | None = None) -> None:
        """Observer back to E0 (or ``energy``), detector, RLS and the latch cleared."""
        self.observer.reset(energy)
        self.oscillation.reset()
        self.rls.reset()
        self.pc_energy = 0.0
        self.pc_conductance = 0.0
        self.pc_floor = 0.0
        self.pc_armed_until = -1
        self.actuator_energy = 0.0
        self.latched = None

    @property
    def time(self) -> float:
        """Time since the monitor started [s] (samples * Ts)."""
        return self.k * self.sample_period

    def pre(self, th_m: float, th_e: float, tau_d: float) -> float:
        """Observe sample k; the (possibly damped) reference for the controller."""
        if not (math.isfinite(th_m) and math.isfinite(th_e) and math.isfinite(tau_d)):
            self.skipped += 1
            return tau_d                      # the controller refuses it (core fault)
        k = self.k
        self.k = k + 1
        tau_s = self.K * (th_e - th_m)
        obs = self.observer
        if obs._started:
            # the power tau_s w_e splits exactly into the spring's stored energy and
            # tau_s w_m, the energy into the actuator (where any dissipation happens)
            self.actuator_energy += 0.5 * (tau_s + self._tau) * (th_m - self._th_m)
        else:
            self.spring_energy0 = 0.5 * tau_s * tau_s / self.K
        self._th_m = th_m
        self._tau = tau_s
        obs.update(tau_s, th_e, k)
        if self.oscillation.update(tau_s, th_e, k) and self.safe_reaction \
                and self.latched is None:
            self.latched = (f'oscillation: band-passed RMS tau_s '
                            f'{self.oscillation.torque_rms:.3g} Nm / th_e '
                            f'{self.oscillation.angle_rms:.3g} rad sustained above '
                            'threshold (latched until reset)')
        self.rls.update(tau_s, th_e)
        if not self.control:
            return tau_d
        e = obs.energy
        if k <= self.pc_armed_until:
            # armed: the floor follows the energy up, less what the port may give back,
            # so each swing that returns more than E_ret is cut and the oscillation
            # decays instead of circling at E = F
            f = e - self._eret
            if f > self.pc_floor:
                self.pc_floor = f
        if e >= self.pc_floor:
            self.pc_conductance = 0.0
            return tau_d
        # below the floor (at first: E < 0, the port generated): (re)arm for T_hold
        self.pc_armed_until = k + self._hold_n
        b0 = self.b0
        if tau_s == 0.0 or b0 <= 0.0:
            self.pc_conductance = 0.0
            return tau_d
        Ts = self.sample_period
        beta = (self.pc_floor - e) / (Ts * tau_s * tau_s)
        if beta >= self._bmax:
            beta = self._bmax
            self.pc_saturated += 1
        self.pc_active += 1
        self.pc_conductance = beta
        self.pc_energy += beta * tau_s * tau_s * Ts
        # w_ref = C_t(tau_s - tau_d): lowering tau_d by (beta / b0) tau_s adds beta tau_s
        # to this sample's velocity reference (b0 = C_t's instantaneous gain)
        return tau_d - (beta / b0) * tau_s

    @property
    def spring_energy(self) -> float:
        """1/2 tau_s^2 / K of the latest sample [J] (the SEA spring's stored energy)."""
        return 0.5 * self._tau * self._tau / self.K

    @property
    def pc_armed(self) -> bool:
        return self.k - 1 <= self.pc_armed_until

    def snapshot(self) -> dict:
        """The values a node publishes / puts in diagnostics."""
        obs = self.observer
        osc = self.oscillation
        est = self.rls.estimate
        Ts = self.sample_period
        return {
            'samples': self.k,
            'energy': obs.energy, 'energy_min': obs.minimum,
            'generation_events': obs.events,
            'last_generation_time': (obs.last_event_sample * Ts
                                     if obs.last_event_sample >= 0 else math.nan),
            'pc_conductance': self.pc_conductance, 'pc_energy': self.pc_energy,
            'pc_active_samples': self.pc_active,
            'pc_floor': self.pc_floor, 'pc_armed': self.pc_armed,
            'actuator_energy': self.actuator_energy, 'spring_energy': self.spring_energy,
            'oscillation_alarm': osc.alarm, 'oscillation_alarms': osc.alarms,
            'oscillation_torque_rms': osc.torque_rms, 'oscillation_angle_rms': osc.angle_rms,
            'oscillation_frequency': osc.frequency,
            'kvir_estimate': est['stiffness'], 'bvir_estimate': est['damping'],
            'mvir_estimate': est['mass'],
        }


class MonitoredController:
    """A ``VSICController`` with the run-time monitor in front of its step.

    ``step(th_m, th_e, tau_d)`` as the core's; every other attribute is the wrapped
    controller's. With ``mode: off`` the step is the controller's step unchanged.
    """

    def __init__(self, controller, params: MonitorParams | None = None):
        params = MonitorParams() if params is None else params
        self.controller = controller
        self.monitor = RuntimeMonitor(params, controller.sample_period,
                                      controller.cfg.plant.stiffness,
                                      self._torque_gain(controller))

    @staticmethod
    def _torque_gain(controller) -> float:
        """b0 of C_t(z): d w_ref / d tau_s within the sample."""
        return float(controller.blocks.torque.b[0])

    def __getattr__(self, name):
        # only reached for names not defined here: the wrapped controller's API
        return getattr(self.__dict__['controller'], name)

    def step(self, th_m: float, th_e: float, tau_d: float) -> ControllerOutput:
        mon = self.monitor
        if not mon.active:
            return self.controller.step(th_m, th_e, tau_d)
        tau_d = mon.pre(th_m, th_e, tau_d)
        out = self.controller.step(th_m, th_e, tau_d)
        if mon.latched is not None and out.fault is None:
            return ControllerOutput(0.0, out.mode, out.tau_s, False, mon.latched, 0.0, 0.0)
        return out

    def reconfigure(self, cfg, limits=None, built=None) -> None:
        self.controller.reconfigure(cfg, limits, built=built)
        self.monitor.K = cfg.plant.stiffness
        self.monitor.b0 = self._torque_gain(self.controller)

    def reset(self) -> None:
        self.controller.reset()
        self.monitor.reset()

    def clear_fault(self) -> None:
        self.controller.clear_fault()
        self.monitor.latched = None

    @property
    def fault(self):
        return self.controller.fault or self.monitor.latched
