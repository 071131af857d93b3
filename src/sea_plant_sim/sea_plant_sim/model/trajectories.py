"""Excitation trajectories for the ideal motion-source environment (pedal angle th_e(t)).

All take numpy arrays or floats for ``t`` and return ``position(t)`` [rad, output side]
and ``velocity(t)`` [rad/s]. A ramp (``ramp_time`` > 0) fades the amplitude in with a
raised cosine (C1: position and velocity start at zero) and, for the chirp, out again.
The chirp's phase is ``scipy.signal.chirp``'s, in closed form (a 'linear' or
'logarithmic' sweep, scipy's and the experiment specs' word; frequencies in rad/s,
scipy's in Hz; the tests compare the two). A float ``t`` (the simulator's per-step
sample) takes the same formulas in ``math``: numpy's scalar path, and scipy's chirp
twice per velocity, cost ~40 us per call, three calls per lockstep step.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np

__all__ = ['Trajectory', 'Hold', 'Sine', 'SteppedSine', 'Chirp']


def _ramp(t, t_in, t_out=None, t_end=None):
    """Raised-cosine envelope and its derivative."""
    t = np.asarray(t, dtype=float)
    env = np.ones_like(t)
    denv = np.zeros_like(t)
    if t.size and t_in <= t.min() and (not t_out or t_end is None or t_out <= 0 or
                                       t.max() <= t_end - t_out):
        return env, denv      # all of t between the ramps (the simulator's sub-steps)
    if t_in > 0:
        r = (t >= 0) & (t < t_in)
        x = np.pi * t[r] / t_in
        env[r] = 0.5 * (1 - np.cos(x))
        denv[r] = 0.5 * np.pi / t_in * np.sin(x)
        env[t < 0] = 0.0
    else:
        env[t < 0] = 0.0
    if t_out and t_end is not None and t_out > 0:
        r = (t > t_end - t_out) & (t <= t_end)
        x = np.pi * (t_end - t[r]) / t_out
        env[r] *= 0.5 * (1 - np.cos(x))
        denv[r] = -0.5 * np.pi / t_out * np.sin(x)
        env[t > t_end] = 0.0
        denv[t > t_end] = 0.0
    return env, denv


@functools.lru_cache(maxsize=8)
def _power_table(base: float, step: float, n: int) -> np.ndarray:
    """``base ** (step * arange(n))``, read-only (shared between calls)."""
    out = base ** (step * np.arange(n))
    out.flags.writeable = False
    return out


def _ramp_scalar(t: float, t_in: float, t_out: float | None = None,
                 t_end: float | None = None):
    """``_ramp`` at one time."""
    if t < 0:
        return 0.0, 0.0
    env, denv = 1.0, 0.0
    if 0 < t_in and t < t_in:
        x = math.pi * t / t_in
        env, denv = 0.5 * (1 - math.cos(x)), 0.5 * math.pi / t_in * math.sin(x)
    if t_out and t_end is not None and t_out > 0:
        if t > t_end:
            return 0.0, 0.0
        if t > t_end - t_out:
            x = math.pi * (t_end - t) / t_out
            env *= 0.5 * (1 - math.cos(x))
            denv = -0.5 * math.pi / t_out * math.sin(x)
    return env, denv


class Trajectory:
    def position(self, t):  # pragma: no cover - interface
        raise NotImplementedError

    def position_grid(self, t0: float, h: float, n: int) -> np.ndarray:
        """``position`` at the ``n`` times ``t0 + h * arange(n)`` (the simulator's sub-step
        boundaries of one period). A trajectory may answer it faster than the array path."""
        return np.asarray(self.position(t0 + h * np.arange(n)), dtype=float)

    def velocity(self, t):  # pragma: no cover - interface
        raise NotImplementedError


@dataclass(frozen=True)
class Hold(Trajectory):
    """Constant angle (a clamped pedal)."""

    angle: float = 0.0

    def position(self, t):
        return np.full_like(np.asarray(t, dtype=float), self.angle)

    def velocity(self, t):
        return np.zeros_like(np.asarray(t, dtype=float))


@dataclass(frozen=True)
class Sine(Trajectory):
    """``offset + env(t) A sin(w t + phase)``; ``frequency`` w in rad/s."""

    amplitude: float = 0.01
    frequency: float = 1.0
    phase: float = 0.0
    offset: float = 0.0
    ramp_time: float = 0.0

    def __post_init__(self):
        for k in ('amplitude', 'frequency', 'phase', 'offset', 'ramp_time'):
            if not math.isfinite(getattr(self, k)):
                raise ValueError(f'Sine.{k} must be finite')
        if self.ramp_time < 0:
            raise ValueError('Sine.ramp_time must be >= 0')

    def position(self, t):
        if isinstance(t, float):
            # a scalar (the simulator's per-step sample): the same formula in ``math``,
            # ~30x cheaper than numpy's scalar path (the real-time cycle's budget)
            env, _ = _ramp_scalar(t, self.ramp_time)
            return self.offset + env * self.amplitude * math.sin(self.frequency * t +
                                                                 self.phase)
        t = np.asarray(t, dtype=float)
        if self.ramp_time <= 0 and t.size and t.min() >= 0:     # no envelope: env = 1
            return self.offset + self.amplitude * np.sin(self.frequency * t + self.phase)
        env, _ = _ramp(t, self.ramp_time)
        return self.offset + env * self.amplitude * np.sin(self.frequency * t + self.phase)

    def velocity(self, t):
        a, w = self.amplitude, self.frequency
        if isinstance(t, float):
            env, denv = _ramp_scalar(t, self.ramp_time)
            return a * (env * w * math.cos(w * t + self.phase) +
                        denv * math.sin(w * t + self.phase))
        t = np.asarray(t, dtype=float)
        env, denv = _ramp(t, self.ramp_time)
        return a * (env * w * np.cos(w * t + self.phase) + denv * np.sin(w * t + self.phase))


@dataclass(frozen=True)
class SteppedSine(Trajectory):
    """A sequence of sines, ``cycles`` periods each, each ramped in over ``ramp_cycles``.

    ``segments()`` gives (t_start, t_end, frequency) for the analysis of each step.
    """

    frequencies: tuple = (1.0, 3.0, 10.0)
    amplitude: float = 0.01
    cycles: float = 5.0
    ramp_cycles: float = 1.0

    def segments(self):
        out, t0 = [], 0.0
        for w in self.frequencies:
            d = (self.cycles + self.ramp_cycles) * 2 * math.pi / w
            out.append((t0, t0 + d, float(w)))
            t0 += d
        return out

    @property
    def duration(self) -> float:
        return self.segments()[-1][1]

    def _eval(self, t, deriv):
        t = np.asarray(t, dtype=float)
        y = np.zeros_like(t)
        for t0, t1, w in self.segments():
            r = (t >= t0) & (t < t1)
            s = Sine(self.amplitude, w, 0.0, 0.0, self.ramp_cycles * 2 * math.pi / w)
            y[r] = s.velocity(t[r] - t0) if deriv else s.position(t[r] - t0)
        return y

    def position(self, t):
        return self._eval(t, False)

    def velocity(self, t):
        return self._eval(t, True)


@dataclass(frozen=True)
class Chirp(Trajectory):
    """Sweep from ``omega_start`` to ``omega_end`` [rad/s] over ``duration`` s, ``method``
    'linear' or 'logarithmic' (w(t) = omega_start (omega_end/omega_start)^(t/duration)),
    amplitude ramped in/out over ``ramp_time``."""

    amplitude: float = 0.01
    omega_start: float = 0.5     # [rad/s]
    omega_end: float = 30.0      # [rad/s]
    duration: float = 20.0
    method: str = 'logarithmic'
    ramp_time: float = 1.0

    def __post_init__(self):
        if self.method not in ('linear', 'logarithmic'):
            raise ValueError("Chirp.method must be 'linear' or 'logarithmic'")
        if not (self.omega_start > 0 and self.omega_end > 0 and self.duration > 0):
            raise ValueError('Chirp needs omega_start, omega_end, duration > 0')

    def _phase_freq(self, t, m=np):
        """(sin phase, cos phase, w) at ``t`` clipped to [0, duration]; ``m`` is numpy,
        or ``math`` for a float. The phase is scipy.signal.chirp's: linear
        w0 t + (w1 - w0) t^2 / (2 T); logarithmic w0 T / ln(w1/w0) ((w1/w0)^(t/T) - 1)
        (w0 t when w1 = w0)."""
        T, w0, w1 = self.duration, self.omega_start, self.omega_end
        t = min(max(t, 0.0), T) if m is math else np.clip(np.asarray(t, dtype=float), 0.0, T)
        if self.method == 'linear':
            w = w0 + (w1 - w0) * t / T
            phase = w0 * t + 0.5 * (w1 - w0) * t * t / T
        elif w1 == w0:
            w = w0 + 0.0 * t
            phase = w0 * t
        else:
            ratio = w1 / w0
            w = w0 * ratio ** (t / T)
            phase = w0 * T / math.log(ratio) * (ratio ** (t / T) - 1.0)
        return m.sin(phase), m.cos(phase), w

    def position(self, t):
        if isinstance(t, float):
            env, _ = _ramp_scalar(t, self.ramp_time, self.ramp_time, self.duration)
            return self.amplitude * env * self._phase_freq(t, math)[0]
        t = np.asarray(t, dtype=float)
        env, _ = _ramp(t, self.ramp_time, self.ramp_time, self.duration)
        s, _, _ = self._phase_freq(t)
        return self.amplitude * env * s

    def position_grid(self, t0: float, h: float, n: int) -> np.ndarray:
        # Between the ramps the envelope is 1, and the logarithmic sweep's
        # ratio^(t/T) at t0 + h j is ratio^(t0/T) times a per-(h, n) power table: two
        # numpy calls where the array path needs about fifteen (the lockstep cycle
        # evaluates this once per period; ~5 us against ~37 us).
        T, r = self.duration, self.ramp_time
        t1 = t0 + h * (n - 1)
        if self.method != 'logarithmic' or self.omega_end == self.omega_start or \
                not (t0 >= r and t1 <= T - r and t0 >= 0.0 and t1 <= T):
            return super().position_grid(t0, h, n)
        w0, ratio = self.omega_start, self.omega_end / self.omega_start
        x = ratio ** (t0 / T) * _power_table(ratio, h / T, n)
        return self.amplitude * np.sin(w0 * T / math.log(ratio) * (x - 1.0))

    def velocity(self, t):
        if isinstance(t, float):
            env, denv = _ramp_scalar(t, self.ramp_time, self.ramp_time, self.duration)
            s, c, w = self._phase_freq(t, math)
            return self.amplitude * (env * w * c + denv * s)
        t = np.asarray(t, dtype=float)
        env, denv = _ramp(t, self.ramp_time, self.ramp_time, self.duration)
        s, c, w = self._phase_freq(t)
        return self.amplitude * (env * w * c + denv * s)

    def instantaneous_frequency(self, t):
        return self._phase_freq(t)[2]
