"""Physical environments coupled at the end effector (pedal), output side.

Sign convention (thesis ch. 2): the spring torque ``tau_s = K (th_e - th_m)`` acts on the
motor as ``+tau_s`` and on the end effector as ``-tau_s``. A linear environment is

    (Je + M) dw_e/dt = -tau_s - Be w_e - Ke (th_e - rest) + tau_ext

with Je the pedal's own inertia (``PlantOptions.end_effector_inertia``) and tau_ext an
impact/disturbance torque (``PlantSimulator.impact``). With no inertia at all the end
effector is massless: first order if Be > 0, algebraic (``th_e = (K th_m + Ke rest +
tau_ext)/(K + Ke)``) if Be = 0 (a pure spring, or a free pedal with tau_s = 0).

:class:`MotionSource` imposes ``th_e(t)`` from a trajectory (an ideal position source,
the impedance-measurement set-up): Z = tau_s / (s th_e).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from sea_vsic_ros.config import ENVIRONMENT_FIELDS

from .trajectories import Hold, Trajectory

__all__ = ['Environment', 'LinearEnvironment', 'Free', 'Inertia', 'Spring',
           'MassSpringDamper', 'HumanArm', 'MotionSource', 'most_destabilizing']


class Environment:
    kind = 'abstract'


@dataclass(frozen=True)
class LinearEnvironment(Environment):
    """Mass-spring-damper at the pedal: M [kg m^2], Be [Nms/rad], Ke [Nm/rad], rest [rad]."""

    mass: float = 0.0
    damping: float = 0.0
    stiffness: float = 0.0
    rest: float = 0.0
    kind = 'linear'

    def __post_init__(self):
        for k in ('mass', 'damping', 'stiffness', 'rest'):
            v = getattr(self, k)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                raise ValueError(f'environment {k} must be a finite number, got {v!r}')
        for k in ('mass', 'damping', 'stiffness'):
            if getattr(self, k) < 0:
                raise ValueError(f'environment {k} must be >= 0 (a passive environment), '
                                 f'got {getattr(self, k)}')


def Free() -> LinearEnvironment:
    """Nothing attached (only the pedal's own inertia, if any)."""
    return LinearEnvironment()


def Inertia(mass: float) -> LinearEnvironment:
    return LinearEnvironment(mass=mass)


def Spring(stiffness: float, rest: float = 0.0) -> LinearEnvironment:
    return LinearEnvironment(stiffness=stiffness, rest=rest)


def MassSpringDamper(mass: float, damping: float, stiffness: float,
                     rest: float = 0.0) -> LinearEnvironment:
    return LinearEnvironment(mass=mass, damping=damping, stiffness=stiffness, rest=rest)


def HumanArm(mass: float = 0.05, damping: float = 1.0, stiffness: float = 50.0,
             rest: float = 0.0) -> LinearEnvironment:
    """A human foot/leg on the pedal as a mass-spring-damper (rotational, at the pedal
    axis). Defaults are an order-of-magnitude placeholder; identify them for a subject."""
    return LinearEnvironment(mass=mass, damping=damping, stiffness=stiffness, rest=rest)


@dataclass(frozen=True)
class MotionSource(Environment):
    """Ideal motion source: th_e(t) = trajectory.position(t) regardless of tau_s."""

    trajectory: Trajectory = Hold()
    kind = 'motion'


def most_destabilizing(rendering: str, magnitudes) -> list:
    """The "most destabilizing environments" of thesis ch. 3.2/8.2 (after Colgate):
    pure inertias for spring/damper (impedance without mass) rendering, pure springs for
    mass rendering, as the thesis's experiments use them; ``magnitudes`` is usually
    log-spaced. Measured here (test_coupled_stability): near the Cor. 5.6 mass bound the
    SEA port is spring-like where Re Z < 0, so springs only catch gross violations and
    inertias are the worst case for mass rendering too (thesis 3.2: "for SEA, inertial
    environments result in the worst case") - pass rendering='spring' to get them."""
    mags = np.atleast_1d(np.asarray(magnitudes, dtype=float))
    if rendering not in ENVIRONMENT_FIELDS:
        raise ValueError(f'unknown rendering {rendering!r}')
    if 'mass' in ENVIRONMENT_FIELDS[rendering]:
        return [Spring(float(m)) for m in mags]
    return [Inertia(float(m)) for m in mags]
