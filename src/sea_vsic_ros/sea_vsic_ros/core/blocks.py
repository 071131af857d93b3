"""Stepping form of the discrete blocks of :mod:`sea_vsic_ros.core.discrete`.

:class:`DiscreteFilter` runs a ``DiscreteTF`` (order <= 2) in direct form I: the state is
the last two inputs and outputs, i.e. physical signals. That choice makes the state

* explicit and serialisable (``get_state``/``set_state`` are four floats),
* meaningful across a coefficient change: after ``retune`` the new coefficients act on
  the same signal history, so integrators continue from their last output (bumpless)
  and filters continue from their last output instead of from a meaningless internal
  state of another realisation.

A filter whose denominator is ``1 - z^-1`` (PI, I) is *integrating*; it supports the
conditional-integration anti-windup of :meth:`DiscreteFilter.output_frozen`: the
proportional increment is kept and the integral increment dropped. For the Tustin PI
``b = (kp + h, h - kp)``: proportional increment ``(b0 - b1)/2 (u - u1)``, integral
increment ``(b0 + b1)/2 (u + u1)``.

Output equals ``scipy.signal.lfilter(b, a, u)`` sample by sample (tested to 1e-12).
"""

from __future__ import annotations

import math

from .discrete import DiscreteTF, DiscretisationError

__all__ = ['DiscreteFilter']


class DiscreteFilter:
    """``y[k] = b0 u[k] + b1 u[k-1] + b2 u[k-2] - a1 y[k-1] - a2 y[k-2]``."""

    __slots__ = ('b0', 'b1', 'b2', 'a1', 'a2', 'u1', 'u2', 'y1', 'y2', 'integrating',
                 'order', 'tf')

    def __init__(self, tf: DiscreteTF):
        self.u1 = self.u2 = self.y1 = self.y2 = 0.0
        self._set_coefficients(tf)

    def _set_coefficients(self, tf: DiscreteTF) -> None:
        b, a = tuple(tf.b), tuple(tf.a)
        if len(b) > 3 or len(a) > 3:
            raise DiscretisationError(f'DiscreteFilter supports order <= 2, got b={b} a={a}')
        if abs(a[0] - 1.0) > 1e-15:
            raise DiscretisationError('DiscreteFilter needs a[0] == 1')
        if not all(math.isfinite(v) for v in b + a):
            raise DiscretisationError(f'non-finite coefficients b={b} a={a}')
        b = b + (0.0,) * (3 - len(b))
        a = a + (0.0,) * (3 - len(a))
        self.b0, self.b1, self.b2 = b
        self.a1, self.a2 = a[1], a[2]
        self.integrating = (a[1] == -1.0 and a[2] == 0.0)
        self.order = max(len(tf.b), len(tf.a)) - 1
        self.tf = tf

    def retune(self, tf: DiscreteTF) -> None:
        """New coefficients, same signal history (u, y): the bumpless gain change."""
        self._set_coefficients(tf)

    # -- stepping --------------------------------------------------------------------
    def output(self, u: float) -> float:
        """y[k] for input u[k] without advancing the state."""
        return (self.b0 * u + self.b1 * self.u1 + self.b2 * self.u2
                - self.a1 * self.y1 - self.a2 * self.y2)

    def output_frozen(self, u: float) -> float:
        """Integrating blocks: y[k] with the integral increment dropped (anti-windup)."""
        if not self.integrating:
            return self.output(u)
        return self.y1 + 0.5 * (self.b0 - self.b1) * (u - self.u1)

    def commit(self, u: float, y: float) -> None:
        """Advance the history by one sample with input u and output y."""
        self.u2 = self.u1
        self.u1 = u
        self.y2 = self.y1
        self.y1 = y

    def step(self, u: float) -> float:
        y = (self.b0 * u + self.b1 * self.u1 + self.b2 * self.u2
             - self.a1 * self.y1 - self.a2 * self.y2)
        self.u2 = self.u1
        self.u1 = u
        self.y2 = self.y1
        self.y1 = y
        return y

    # -- state -----------------------------------------------------------------------
    def reset(self, u: float = 0.0, y: float = 0.0) -> None:
        """History as if input u and output y had been constant forever."""
        self.u1 = self.u2 = float(u)
        self.y1 = self.y2 = float(y)

    def steady_output(self, u: float) -> float:
        """DC output for a constant input u (inf for an integrator with u != 0)."""
        g = self.tf.dcgain()
        return 0.0 if u == 0.0 else g * u

    def get_state(self) -> tuple:
        return (self.u1, self.u2, self.y1, self.y2)

    def set_state(self, state) -> None:
        u1, u2, y1, y2 = (float(v) for v in state)
        if not all(math.isfinite(v) for v in (u1, u2, y1, y2)):
            raise ValueError(f'non-finite filter state {state!r}')
        self.u1, self.u2, self.y1, self.y2 = u1, u2, y1, y2

    def __repr__(self) -> str:
        return f'DiscreteFilter(b={self.tf.b}, a={self.tf.a}, state={self.get_state()})'
