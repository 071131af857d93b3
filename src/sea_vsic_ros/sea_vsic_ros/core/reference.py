"""Virtual-environment (VE) reference generator: measured th_e -> desired torque tau_d.

``tau_d = Z_d(z) th_e`` with ``Z_d`` the discretisation of
``Kref G_k + Bref s G + Mref s^2 G^2``, ``G = wa/(s+wa)`` (thesis Eqn. 5.4; spring,
damper, mass, Voigt, mass-damper, mass-spring-damper, null) from
:func:`sea_vsic_ros.core.discrete.environment_impedance`. Positions are OUTPUT side
(pedal angle, rad); torques output side (Nm). The environment parameters are never
scaled by the transmission ratio (they live at the pedal).

Bad input at run time (non-finite th_e) gives ``tau_d = 0`` and sets ``fault``; the
filter state is not touched, ``rejected`` counts such samples. A reconfigure is
validated completely before anything changes (atomic) and is bumpless: the output jump
the new parameters would cause is carried as an offset that decays with time constant
``bumpless_time_constant`` (0 disables it).
"""

from __future__ import annotations

import math

from ..config import ConfigError, EnvironmentParams
from .blocks import DiscreteFilter
from .discrete import environment_impedance

__all__ = ['ReferenceGenerator']


class ReferenceGenerator:
    """Stepping VE ``Z_d``: one ``step(th_e)`` per sample period."""

    def __init__(self, env: EnvironmentParams, sample_period: float,
                 bumpless_time_constant: float = 0.05):
        if not isinstance(env, EnvironmentParams):
            raise ConfigError(f'env must be EnvironmentParams, got {type(env).__name__}')
        tf = environment_impedance(env, sample_period)
        if not (isinstance(bumpless_time_constant, (int, float))
                and math.isfinite(bumpless_time_constant) and bumpless_time_constant >= 0):
            raise ConfigError('bumpless_time_constant must be finite and >= 0')
        self.env = env
        self.sample_period = float(sample_period)
        self.bumpless_time_constant = float(bumpless_time_constant)
        self._decay = (math.exp(-self.sample_period / self.bumpless_time_constant)
                       if self.bumpless_time_constant > 0 else 0.0)
        self._filter = DiscreteFilter(tf)
        self._offset = 0.0
        self.fault: str | None = None
        self.rejected = 0
        self.last_tau_d = 0.0

    @property
    def tf(self):
        return self._filter.tf

    def step(self, th_e: float) -> float:
        """tau_d for the pedal angle th_e [rad, output side]."""
        if not math.isfinite(th_e):
            self.fault = f'non-finite th_e ({th_e})'
            self.rejected += 1
            self.last_tau_d = 0.0
            return 0.0
        f = self._filter
        y = (f.b0 * th_e + f.b1 * f.u1 + f.b2 * f.u2 - f.a1 * f.y1 - f.a2 * f.y2)
        if not math.isfinite(y):
            self.fault = 'non-finite VE output; state reset'
            self.rejected += 1
            f.reset()
            self._offset = 0.0
            self.last_tau_d = 0.0
            return 0.0
        f.u2 = f.u1
        f.u1 = th_e
        f.y2 = f.y1
        f.y1 = y
        self.fault = None
        off = self._offset
        if off != 0.0:
            y += off
            off *= self._decay
            self._offset = off if abs(off) > 1e-15 else 0.0
        self.last_tau_d = y
        return y

    def reconfigure(self, env: EnvironmentParams, sample_period: float | None = None) -> None:
        """New VE parameters at the next step, bumpless and atomic (raises, changes
        nothing, on invalid parameters)."""
        if not isinstance(env, EnvironmentParams):
            raise ConfigError(f'env must be EnvironmentParams, got {type(env).__name__}')
        ts = self.sample_period if sample_period is None else float(sample_period)
        tf = environment_impedance(env, ts)      # raises before anything changes
        f = self._filter
        u_next = f.u1                             # assume th_e unchanged at the next step
        y_old = f.output(u_next) + self._offset   # what the next step would output
        f.retune(tf)
        y_new = f.output(u_next)
        self.env = env
        if ts != self.sample_period:
            self.sample_period = ts
            self._decay = (math.exp(-ts / self.bumpless_time_constant)
                           if self.bumpless_time_constant > 0 else 0.0)
        self._offset = (y_old - y_new) if self._decay > 0 else 0.0

    def reset(self) -> None:
        self._filter.reset()
        self._offset = 0.0
        self.fault = None
        self.last_tau_d = 0.0

    def get_state(self) -> dict:
        return {'filter': self._filter.get_state(), 'offset': self._offset,
                'last_tau_d': self.last_tau_d}

    def set_state(self, state: dict) -> None:
        offset = float(state['offset'])
        if not math.isfinite(offset):
            raise ValueError('non-finite offset')
        self._filter.set_state(state['filter'])
        self._offset = offset
        self.last_tau_d = float(state.get('last_tau_d', 0.0))
