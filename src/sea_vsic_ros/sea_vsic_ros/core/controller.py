"""One VSIC control step (thesis Fig. 2.2/3.1), ROS-free, one call per sample.

Sides and units (the convention of the whole suite, docs/architecture.md section 3)
----------------------------------------------------------------------------
Everything the controller reads and writes is at the OUTPUT (pedal) side:

* ``th_m`` = motor angle / n  [rad]  (motor encoder divided by the transmission ratio),
* ``th_e`` = pedal angle      [rad],
* ``tau_s = K (th_e - th_m)`` [Nm] spring torque from the deflection,
* ``command`` = ``tau_m`` [Nm] = n * motor torque (torque mode) or
  ``w_ref`` [rad/s] = motor velocity reference / n (velocity mode),
* ``ControllerLimits`` are output-side too (``ControllerLimits.from_motor_side``).

The gains of ``SystemConfig`` are motor-side as the thesis states them; the controller
runs ``cfg.output_side()`` (Jeq = n^2 J, Pm_eq = n^2 Pm, Pt_eq = Pt / n), so the
equations of ch. 2-7 (n = 1) hold unchanged. A bridge to hardware converts with n.

The step
--------
    tau_s = K (th_e - th_m)
    w_ref = C_t(z) (tau_s - tau_d)          clipped to +-velocity_limit
    w_hat = F(z) s th_m                     (torque mode only)
    tau_m = C_m(z) (w_ref - w_hat)          clipped to +-torque_limit

with the coefficients of :mod:`sea_vsic_ros.core.discrete`. The command computed from
the sample-k measurements is meant to be held over [t_k, t_k+1) (no computation delay in
the model; the sampled-loop analysis takes extra delay as a parameter).

Anti-windup: conditional integration. When an output saturates and an integrating block
(PI, I) would push it further in, that block's integral increment is dropped for the
sample (``DiscreteFilter.output_frozen``).

Bumpless, atomic reconfigure: the new configuration is built and checked completely
(including the sampled clamped-pedal stability check; in velocity mode the torque loop
around an ideal velocity source) before anything changes; the
filters keep their signal histories, and the output jump the new gains would cause is
carried as an offset that decays with ``limits.bumpless_time_constant``.

Faults: a non-finite input gives a zero command with ``fault`` set and leaves the state
untouched (counted in ``rejected``); a deflection beyond ``deflection_limit`` latches a
zero command until :meth:`VSICController.reset` or :meth:`clear_fault`. A zero command
is zero torque (torque mode) or zero velocity (velocity mode: the drive holds).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Mapping

from .. import param_schema as _schema
from ..config import ConfigError, SystemConfig
from .blocks import DiscreteFilter
from .discrete import controller_blocks
from .plant_model import check_sampled_stability

__all__ = ['ControllerLimits', 'ControllerOutput', 'VSICController']


@dataclass(frozen=True)
class ControllerLimits:
    """Output-side limits (flat names ``limits.*``). inf = no limit."""

    torque_limit: float = math.inf        # |tau_m| [Nm, output side]   limits.torque
    velocity_limit: float = math.inf      # |w_ref| [rad/s, output side] limits.velocity
    deflection_limit: float = math.inf    # |th_e - th_m| [rad]          limits.deflection
    bumpless_time_constant: float = 0.05  # [s] decay of the gain-change offset, 0 = off
    check_stability: bool = True          # reject configs whose sampled loop is unstable
    #                                       (clamped pedal; velocity mode: ideal drive)

    #: flat name -> field (parameters.yaml ``fields: ControllerLimits``)
    FLAT_NAMES = _schema.fields('ControllerLimits')

    def __post_init__(self):
        for name in ('torque_limit', 'velocity_limit', 'deflection_limit'):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or math.isnan(v) \
                    or v <= 0.0:
                raise ConfigError(f'limits.{name}: must be > 0 (inf = none), got {v!r}')
        t = self.bumpless_time_constant
        if isinstance(t, bool) or not isinstance(t, (int, float)) or not math.isfinite(t) \
                or t < 0.0:
            raise ConfigError(f'limits.bumpless_time_constant: must be >= 0, got {t!r}')
        if not isinstance(self.check_stability, bool):
            raise ConfigError('limits.check_stability: expected a bool')

    @classmethod
    def from_flat(cls, flat: Mapping[str, Any]) -> 'ControllerLimits':
        kw = {}
        for k, attr in cls.FLAT_NAMES.items():
            if k in flat:
                v = flat[k]
                kw[attr] = float(v) if isinstance(v, int) and not isinstance(v, bool) else v
        return cls(**kw)

    def to_flat(self) -> dict:
        return {k: getattr(self, a) for k, a in self.FLAT_NAMES.items()}

    @classmethod
    def from_motor_side(cls, transmission_ratio: float, motor_torque_limit: float = math.inf,
                        motor_velocity_limit: float = math.inf, **kw) -> 'ControllerLimits':
        """Motor-side drive limits -> output side (torque * n, velocity / n)."""
        n = float(transmission_ratio)
        return cls(torque_limit=motor_torque_limit * n,
                   velocity_limit=motor_velocity_limit / n, **kw)


class ControllerOutput:
    """Result of one step. ``command`` is tau_m (torque mode) or w_ref (velocity)."""

    __slots__ = ('command', 'mode', 'tau_s', 'saturated', 'fault', 'w_ref', 'w_hat')

    def __init__(self, command, mode, tau_s, saturated, fault, w_ref, w_hat):
        self.command = command
        self.mode = mode
        self.tau_s = tau_s
        self.saturated = saturated
        self.fault = fault
        self.w_ref = w_ref
        self.w_hat = w_hat

    def __repr__(self):
        return (f'ControllerOutput(command={self.command!r}, mode={self.mode!r}, '
                f'tau_s={self.tau_s!r}, saturated={self.saturated}, fault={self.fault!r})')


class VSICController:
    """VSIC step: ``step(th_m, th_e, tau_d) -> ControllerOutput`` (output side)."""

    def __init__(self, cfg: SystemConfig, limits: ControllerLimits | None = None):
        limits = ControllerLimits() if limits is None else limits
        built = self._build(cfg, limits)
        self._install(*built)
        self._ct = DiscreteFilter(built[1].torque)
        self._cm = DiscreteFilter(built[1].motion)
        self._vel = DiscreteFilter(built[1].velocity)
        self._offset = 0.0
        self._last = (0.0, 0.0, 0.0)
        self._latched: str | None = None
        self.rejected = 0
        self.saturations = 0

    # -- configuration ------------------------------------------------------------
    @staticmethod
    def _build(cfg: SystemConfig, limits: ControllerLimits):
        if not isinstance(cfg, SystemConfig):
            raise ConfigError(f'cfg must be SystemConfig, got {type(cfg).__name__}')
        if not isinstance(limits, ControllerLimits):
            raise ConfigError(f'limits must be ControllerLimits, got {type(limits).__name__}')
        blocks = controller_blocks(cfg)
        if limits.check_stability:
            check_sampled_stability(cfg)
        return cfg, blocks, limits

    def prepared(self):
        """``(cfg, blocks, limits)`` in force: what ``reconfigure(built=...)`` takes."""
        return self.cfg, self.blocks, self.limits

    def _install(self, cfg, blocks, limits):
        self.cfg = cfg
        self.limits = limits
        self.blocks = blocks
        self.mode = cfg.command_mode
        self.sample_period = blocks.sample_period
        self._K = cfg.plant.stiffness
        self._torque_mode = cfg.command_mode == 'torque'
        self._tl = limits.torque_limit
        self._vl = limits.velocity_limit
        self._dl = limits.deflection_limit
        tc = limits.bumpless_time_constant
        self._decay = math.exp(-blocks.sample_period / tc) if tc > 0 else 0.0

    def reconfigure(self, cfg: SystemConfig, limits: ControllerLimits | None = None,
                    built=None) -> None:
        """Switch to ``cfg`` (and ``limits``) at the next step: atomic and bumpless.

        Raises ConfigError (nothing changed) for invalid or sampled-unstable settings or
        for a change of ``command_mode`` (the command changes meaning: restart instead).
        ``built``: ``(cfg, blocks, limits)`` of another controller built from the same
        ``cfg`` and ``limits`` (``prepared()``), so that a loop can discretise off its
        cycle (the discretisation and stability check take milliseconds).
        """
        limits = self.limits if limits is None else limits
        cfg_, blocks, limits = self._build(cfg, limits) if built is None else built
        if cfg.command_mode != self.mode:
            raise ConfigError('command_mode cannot change at run time '
                              f'({self.mode} -> {cfg.command_mode}); restart the controller')
        saved = self.get_state()
        try:
            y_old = self._compute(*self._last)[0] + self._offset
            self._install(cfg_, blocks, limits)
            self._ct.retune(blocks.torque)
            self._cm.retune(blocks.motion)
            self._vel.retune(blocks.velocity)
            y_new = self._compute(*self._last)[0]
            self._offset = (y_old - y_new) if self._decay > 0 else 0.0
            if not math.isfinite(self._offset):
                self._offset = 0.0
        except Exception:
            # put everything back: a reconfigure is all or nothing
            old = saved['config']
            self._install(old['cfg'], old['blocks'], old['limits'])
            self._ct.retune(old['blocks'].torque)
            self._cm.retune(old['blocks'].motion)
            self._vel.retune(old['blocks'].velocity)
            self.set_state(saved)
            raise

    # -- stepping -----------------------------------------------------------------
    def _compute(self, th_m: float, th_e: float, tau_d: float):
        """(command before offset & clip, e_t, w_ref_raw, e_m, w_hat), no state change."""
        e_t = self._K * (th_e - th_m) - tau_d
        w_ref = self._ct.output(e_t)
        if not self._torque_mode:
            return w_ref, e_t, w_ref, 0.0, 0.0
        vl = self._vl
        w_ref_c = vl if w_ref > vl else (-vl if w_ref < -vl else w_ref)
        w_hat = self._vel.output(th_m)
        e_m = w_ref_c - w_hat
        return self._cm.output(e_m), e_t, w_ref, e_m, w_hat

    def _fault_output(self, reason: str, tau_s: float) -> ControllerOutput:
        return ControllerOutput(0.0, self.mode, tau_s, False, reason, 0.0, 0.0)

    def step(self, th_m: float, th_e: float, tau_d: float) -> ControllerOutput:
        """Command for the sample (th_m, th_e, tau_d) [rad, rad, Nm; output side]."""
        if not (math.isfinite(th_m) and math.isfinite(th_e) and math.isfinite(tau_d)):
            self.rejected += 1
            bad = [n for n, v in (('th_m', th_m), ('th_e', th_e), ('tau_d', tau_d))
                   if not math.isfinite(v)]
            return self._fault_output(f'non-finite input: {", ".join(bad)}', 0.0)
        defl = th_e - th_m
        tau_s = self._K * defl
        if self._latched is not None:
            return self._fault_output(self._latched, tau_s)
        if abs(defl) > self._dl:
            self._latched = (f'deflection limit: |th_e - th_m| = {abs(defl):.4g} rad > '
                             f'{self._dl:.4g} rad (latched until reset)')
            return self._fault_output(self._latched, tau_s)

        ct = self._ct
        e_t = tau_s - tau_d
        w_ref = ct.output(e_t)
        vl = self._vl
        off = self._offset
        saturated = False
        if not self._torque_mode:
            cmd = w_ref + off
            if cmd > vl or cmd < -vl:
                saturated = True
                if ct.integrating:
                    w_f = ct.output_frozen(e_t)
                    if (cmd > vl and w_f < w_ref) or (cmd < -vl and w_f > w_ref):
                        w_ref = w_f
                        cmd = w_ref + off
                cmd = vl if cmd > vl else (-vl if cmd < -vl else cmd)
            if not math.isfinite(cmd):
                return self._nonfinite_state()
            ct.commit(e_t, w_ref)
            w_hat = 0.0
        else:
            cm = self._cm
            vel = self._vel
            w_hat = vel.output(th_m)
            w_ref_c = vl if w_ref > vl else (-vl if w_ref < -vl else w_ref)
            if w_ref_c != w_ref:
                saturated = True
                if ct.integrating:
                    w_f = ct.output_frozen(e_t)
                    if (w_ref > vl and w_f < w_ref) or (w_ref < -vl and w_f > w_ref):
                        w_ref = w_f
                        w_ref_c = vl if w_ref > vl else (-vl if w_ref < -vl else w_ref)
            e_m = w_ref_c - w_hat
            tau = cm.output(e_m)
            cmd = tau + off
            tl = self._tl
            if cmd > tl or cmd < -tl:
                saturated = True
                high = cmd > tl
                if ct.integrating:   # torque loop integrator pushing further in?
                    w_f = ct.output_frozen(e_t)
                    push = cm.b0 * (w_ref - w_f)
                    if (high and push > 0.0) or (not high and push < 0.0):
                        w_ref = w_f
                        w_ref_c = vl if w_ref > vl else (-vl if w_ref < -vl else w_ref)
                        e_m = w_ref_c - w_hat
                        tau = cm.output(e_m)
                if cm.integrating:
                    t_f = cm.output_frozen(e_m)
                    if (high and t_f < tau) or (not high and t_f > tau):
                        tau = t_f
                cmd = tau + off
                cmd = tl if cmd > tl else (-tl if cmd < -tl else cmd)
            if not math.isfinite(cmd):
                return self._nonfinite_state()
            ct.commit(e_t, w_ref)
            vel.commit(th_m, w_hat)
            cm.commit(e_m, tau)
        if off != 0.0:
            off *= self._decay
            self._offset = off if abs(off) > 1e-15 else 0.0
        if saturated:
            self.saturations += 1
        self._last = (th_m, th_e, tau_d)
        return ControllerOutput(cmd, self.mode, tau_s, saturated, None, w_ref, w_hat)

    def _nonfinite_state(self) -> ControllerOutput:
        self.rejected += 1
        self.reset()
        return self._fault_output('non-finite controller output; state reset', 0.0)

    # -- state --------------------------------------------------------------------
    def reset(self) -> None:
        """Zero all filter histories, the bumpless offset and a latched fault."""
        for f in (self._ct, self._cm, self._vel):
            f.reset()
        self._offset = 0.0
        self._last = (0.0, 0.0, 0.0)
        self._latched = None

    def clear_fault(self) -> None:
        self._latched = None

    @property
    def fault(self) -> str | None:
        """The latched fault, if any."""
        return self._latched

    def get_state(self) -> dict:
        """Serialisable state (plus the current configuration, for a rollback)."""
        return {'torque': self._ct.get_state(), 'motion': self._cm.get_state(),
                'velocity': self._vel.get_state(), 'offset': self._offset,
                'last': self._last, 'latched': self._latched,
                'config': {'cfg': self.cfg, 'blocks': self.blocks, 'limits': self.limits}}

    def set_state(self, state: dict) -> None:
        """Restore filter histories/offset/fault of ``get_state`` (not the config)."""
        offset = float(state['offset'])
        last = tuple(float(v) for v in state['last'])
        if not math.isfinite(offset) or not all(math.isfinite(v) for v in last):
            raise ValueError('non-finite controller state')
        self._ct.set_state(state['torque'])
        self._cm.set_state(state['motion'])
        self._vel.set_state(state['velocity'])
        self._offset = offset
        self._last = last
        self._latched = state.get('latched')

    def with_config_values(self, **flat) -> SystemConfig:
        """Convenience: ``cfg.with_values(**flat)`` of the running configuration."""
        return self.cfg.with_values(**flat)
