"""Flat ROS parameters of the simulator node -> ``sea_plant_sim.model`` objects.

Names (all read-only at run time except ``impact.*``; a different plant or environment
is a restart):

* ``sim.*``: the fields of ``PlantOptions`` (output side). ROS parameters cannot be inf
  or None, so ``sim.torque_limit: 0`` means no saturation and ``sim.drive_gains`` =
  ``controller`` makes the simulated drive use ``motion_controller.kp/ki`` (the drive
  of velocity mode closes the motion loop with the controller's C_m), ``own`` uses
  ``sim.drive_kp/ki`` (motor side).
* ``coupling.*``: what is attached to the pedal: ``coupling.type`` = free | inertia |
  spring | mass_spring_damper (e.g. a human-leg model) | motion_source; values
  ``coupling.mass`` [kg m^2], ``coupling.damping`` [Nms/rad], ``coupling.stiffness``
  [Nm/rad], ``coupling.rest`` [rad]. The "most destabilizing environments" of ch. 8.2
  are ``inertia`` (spring/damper rendering) and ``spring`` (mass rendering).
* ``excitation.*`` (motion_source only): ``excitation.type`` = hold | sine |
  stepped_sine | chirp; amplitude [rad], frequency [rad/s], phase [rad], offset [rad],
  ramp_time [s], frequencies [rad/s list], cycles, ramp_cycles, f0/f1 [rad/s],
  duration [s], method (linear | exponential), angle [rad] (hold).
* ``impact.torque`` [Nm], ``impact.duration`` [s]: the disturbance ``plant/impact``
  applies (``PlantSimulator.impact``).
"""

from __future__ import annotations

import math
from typing import Any, Mapping

from sea_vsic_ros.config import SystemConfig
from sea_vsic_ros.nodes.params import BIG, ParamSpec

COUPLING_TYPES = ('free', 'inertia', 'spring', 'mass_spring_damper', 'motion_source')
EXCITATION_TYPES = ('hold', 'sine', 'stepped_sine', 'chirp')


def _d(name, default, desc, unit, lo=0.0, hi=BIG, ro=True):
    return ParamSpec(name, float(default), 'double', desc, unit, lo, hi, read_only=ro)


def simulator_specs() -> list[ParamSpec]:
    return [
        ParamSpec('sim.substeps', 10, 'int', 'integration sub-steps per control period',
                  lo=1, hi=10000, read_only=True),
        _d('sim.coulomb_friction', 0.0, 'Coulomb friction Fc, output side', 'Nm'),
        _d('sim.stiction_velocity', 1e-6, 'motor speed below which it may stick', 'rad/s',
           1e-12),
        _d('sim.torque_limit', 0.0, 'actuator torque saturation, output side (0 = none)',
           'Nm'),
        _d('sim.end_effector_inertia', 0.0, 'the pedal\'s own inertia Je', 'kg m^2'),
        ParamSpec('sim.motor_counts_per_rev', 0, 'int', 'motor encoder counts per motor '
                  'revolution (0 = ideal)', lo=0, hi=2**40, read_only=True),
        ParamSpec('sim.end_effector_counts_per_rev', 0, 'int', 'pedal encoder counts per '
                  'revolution (0 = ideal)', lo=0, hi=2**40, read_only=True),
        _d('sim.motor_noise_std', 0.0, 'motor position noise, output side', 'rad'),
        _d('sim.end_effector_noise_std', 0.0, 'pedal position noise', 'rad'),
        _d('sim.drive_rate_hz', 10000.0, 'velocity mode: drive loop rate (an integer '
           'multiple of loop.rate_hz)', 'Hz', 1.0),
        ParamSpec('sim.drive_gains', 'controller', 'string', 'velocity mode: drive velocity '
                  'loop gains from motion_controller.* or own sim.drive_kp/ki',
                  choices=('controller', 'own'), read_only=True),
        _d('sim.drive_kp', 0.0, 'drive velocity P gain, motor side (sim.drive_gains=own)',
           'Nms/rad', -BIG),
        _d('sim.drive_ki', 0.0, 'drive velocity I gain, motor side (sim.drive_gains=own)',
           'Nm/rad', -BIG),
        _d('sim.drive_velocity_cutoff', 0.0, 'drive velocity filter (0 = none)', 'rad/s'),
        ParamSpec('coupling.type', 'free', 'string', 'what is attached to the pedal',
                  choices=COUPLING_TYPES, read_only=True),
        _d('coupling.mass', 0.0, 'attached inertia', 'kg m^2'),
        _d('coupling.damping', 0.0, 'attached damping', 'Nms/rad'),
        _d('coupling.stiffness', 0.0, 'attached stiffness', 'Nm/rad'),
        _d('coupling.rest', 0.0, 'rest angle of the attached spring', 'rad', -BIG),
        ParamSpec('excitation.type', 'hold', 'string', 'motion source trajectory',
                  choices=EXCITATION_TYPES, read_only=True),
        _d('excitation.amplitude', 0.01, 'amplitude', 'rad', -BIG),
        _d('excitation.frequency', 1.0, 'sine frequency w', 'rad/s'),
        _d('excitation.phase', 0.0, 'sine phase', 'rad', -BIG),
        _d('excitation.offset', 0.0, 'sine offset', 'rad', -BIG),
        _d('excitation.ramp_time', 0.0, 'raised-cosine ramp-in (and out, chirp)', 's'),
        ParamSpec('excitation.frequencies', [1.0, 3.0, 10.0], 'double_array',
                  'stepped sine frequencies', 'rad/s', read_only=True),
        _d('excitation.cycles', 5.0, 'stepped sine: periods per frequency', '-'),
        _d('excitation.ramp_cycles', 1.0, 'stepped sine: ramp-in periods per frequency', '-'),
        _d('excitation.f0', 0.5, 'chirp start frequency', 'rad/s', 1e-9),
        _d('excitation.f1', 30.0, 'chirp end frequency', 'rad/s', 1e-9),
        _d('excitation.duration', 20.0, 'chirp duration', 's', 1e-9),
        ParamSpec('excitation.method', 'exponential', 'string', 'chirp sweep law',
                  choices=('linear', 'exponential'), read_only=True),
        _d('excitation.angle', 0.0, 'hold angle', 'rad', -BIG),
        _d('impact.torque', 1.0, 'plant/impact: external torque on the pedal', 'Nm', -BIG,
           ro=False),
        _d('impact.duration', 0.01, 'plant/impact: duration of that torque', 's', 1e-6,
           ro=False),
    ]


def plant_options(flat: Mapping[str, Any]):
    from .model import PlantOptions
    own = flat['sim.drive_gains'] == 'own'
    return PlantOptions(
        substeps=int(flat['sim.substeps']),
        coulomb_friction=flat['sim.coulomb_friction'],
        stiction_velocity=flat['sim.stiction_velocity'],
        torque_limit=flat['sim.torque_limit'] or math.inf,
        end_effector_inertia=flat['sim.end_effector_inertia'],
        motor_counts_per_rev=int(flat['sim.motor_counts_per_rev']),
        end_effector_counts_per_rev=int(flat['sim.end_effector_counts_per_rev']),
        motor_noise_std=flat['sim.motor_noise_std'],
        end_effector_noise_std=flat['sim.end_effector_noise_std'],
        drive_rate_hz=flat['sim.drive_rate_hz'],
        drive_kp=flat['sim.drive_kp'] if own else None,
        drive_ki=flat['sim.drive_ki'] if own else None,
        drive_velocity_cutoff=flat['sim.drive_velocity_cutoff'])


def trajectory(flat: Mapping[str, Any]):
    from . import model as m
    t = flat['excitation.type']
    if t == 'hold':
        return m.Hold(flat['excitation.angle'])
    if t == 'sine':
        return m.Sine(amplitude=flat['excitation.amplitude'],
                      frequency=flat['excitation.frequency'], phase=flat['excitation.phase'],
                      offset=flat['excitation.offset'], ramp_time=flat['excitation.ramp_time'])
    if t == 'stepped_sine':
        return m.SteppedSine(frequencies=tuple(float(x) for x in flat['excitation.frequencies']),
                             amplitude=flat['excitation.amplitude'],
                             cycles=flat['excitation.cycles'],
                             ramp_cycles=flat['excitation.ramp_cycles'])
    if t == 'chirp':
        # the ROS parameters keep their declared names (excitation.f0/f1 in rad/s,
        # method 'exponential') until the parameter schema renames them
        return m.Chirp(amplitude=flat['excitation.amplitude'],
                       omega_start=flat['excitation.f0'], omega_end=flat['excitation.f1'],
                       duration=flat['excitation.duration'],
                       method=('logarithmic' if flat['excitation.method'] == 'exponential'
                               else flat['excitation.method']),
                       ramp_time=flat['excitation.ramp_time'])
    raise ValueError(f'excitation.type: unknown {t!r}')


def environment(flat: Mapping[str, Any]):
    from . import model as m
    t = flat['coupling.type']
    if t == 'motion_source':
        return m.MotionSource(trajectory(flat))
    if t == 'free':
        return m.Free()
    if t == 'inertia':
        return m.Inertia(flat['coupling.mass'])
    if t == 'spring':
        return m.Spring(flat['coupling.stiffness'], flat['coupling.rest'])
    if t == 'mass_spring_damper':
        return m.MassSpringDamper(flat['coupling.mass'], flat['coupling.damping'],
                                  flat['coupling.stiffness'], flat['coupling.rest'])
    raise ValueError(f'coupling.type: unknown {t!r}')


def build_simulator(flat: Mapping[str, Any]):
    """The PlantSimulator a plant_sim node with these flat parameters runs."""
    from .model import PlantSimulator
    cfg = SystemConfig.from_flat(flat)
    return PlantSimulator(cfg, plant_options(flat), environment(flat), seed=int(flat['seed']))
