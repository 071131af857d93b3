"""System identification experiment (thesis ch. 8.1, 4.5.1, 3.3).

1. Static stiffness: actuator locked (the drive holds the motor: velocity mode,
   w_ref = 0, a stiff PI drive loop), the pre-determined torques of the spec applied at
   the pedal one after another, the spring deflection d = th_e - th_m averaged over
   the second half of each hold; K by least squares (``sysid.fit_static_stiffness``).
2. Closed-loop J, B: velocity mode with the drive's P loop Pm (``sim.drive_gains:
   controller``), pedal free, a logarithmic velocity-reference chirp over
   [f_start_hz, f_end_hz]; the first-order model w_m/w_ref = Pm/(J s + B + Pm) is fitted
   (``sysid.fit_closed_loop_first_order``) on the output side (Pm_eq = n^2 Pm) and mapped
   back to the motor side (J = Jeq/n^2, B = Beq/n^2).

Backend ``batch``: the ROS-free ``sea_plant_sim.model.PlantSimulator`` through its
public API (``step``, ``impact``). On hardware the static torques need an external
load (prompted). Writes a ROS 2 params file with the identified plant.* values.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
from scipy import signal

from sea_vsic_ros.config import SystemConfig

from .experiment_spec import SystemIdSpec
from .sysid import fit_closed_loop_first_order, fit_static_stiffness

HOLD_TIME = 0.5     # s per static torque


def static_stiffness_sim(spec: SystemIdSpec, cfg: SystemConfig):
    from sea_plant_sim.model import Free, PlantOptions, PlantSimulator
    c = cfg.with_values(command_mode='velocity')
    # a locked actuator: stiff PI drive loop holding w = 0 (motor side gains)
    opts = PlantOptions(drive_kp=50 * cfg.motion_controller.kp, drive_ki=50.0)
    sim = PlantSimulator(c, opts, Free())
    n_hold = int(round(HOLD_TIME / c.loop.period))
    defl = []
    for tau in spec.torques:
        sim.impact(float(tau), HOLD_TIME)
        d = []
        for k in range(n_hold):
            m = sim.step(0.0)
            if k >= n_hold // 2:
                d.append(m.th_e - m.th_m)
        defl.append(float(np.mean(d)))
    return np.array(spec.torques, float), np.array(defl)


def closed_loop_chirp_sim(spec: SystemIdSpec, cfg: SystemConfig):
    from sea_plant_sim.model import Free, PlantSimulator
    c = cfg.with_values(command_mode='velocity')
    sim = PlantSimulator(c, None, Free())
    Ts = c.loop.period
    t = np.arange(int(round(spec.duration / Ts))) * Ts
    w_ref = spec.amplitude * signal.chirp(t, spec.f_start_hz, spec.duration, spec.f_end_hz,
                                          method='logarithmic', phi=-90.0)
    w_m = np.empty_like(w_ref)
    for k, r in enumerate(w_ref):
        w_m[k] = sim.step(float(r)).w_m
    # w_m[k] is measured after the command of sample k was applied: one-step response
    return t, w_ref, np.concatenate([[0.0], w_m[:-1]])


def identify(spec: SystemIdSpec, cfg: SystemConfig, static=None, chirp=None) -> dict:
    tau, defl = static if static is not None else static_stiffness_sim(spec, cfg)
    kfit = fit_static_stiffness(tau, defl)
    t, w_ref, w_m = chirp if chirp is not None else closed_loop_chirp_sim(spec, cfg)
    n = cfg.plant.transmission_ratio
    pm_eq = n * n * cfg.motion_controller.kp
    fit = fit_closed_loop_first_order(w_ref, w_m, cfg.loop.period, pm_eq)
    return {'stiffness': kfit.stiffness, 'stiffness_r2': kfit.r2,
            'inertia': fit.inertia / n ** 2, 'damping': fit.damping / n ** 2,
            'closed_loop_r2': fit.r2, 'closed_loop_pole': fit.pole,
            'delay_samples': fit.delay_samples, 'motion_kp': cfg.motion_controller.kp,
            'transmission_ratio': n,
            'truth': {'stiffness': cfg.plant.stiffness, 'inertia': cfg.plant.inertia,
                      'damping': cfg.plant.damping}}


def write_identified_params(path: str | Path, ident: dict, cfg: SystemConfig) -> Path:
    import yaml
    doc = {'/**': {'ros__parameters': {'plant': {
        'stiffness': float(ident['stiffness']), 'inertia': float(ident['inertia']),
        'damping': float(ident['damping']),
        'transmission_ratio': float(cfg.plant.transmission_ratio)}}}}
    path = Path(path)
    path.write_text('# identified by sea_experiments system_id (thesis ch. 8.1)\n'
                    + yaml.safe_dump(doc, sort_keys=False))
    return path


def _plant_only(folder, tag, cfg, plant, env):
    from .ros_runner import Suite, write_params_file
    pf = write_params_file(Path(folder) / 'params' / f'{tag}.yaml', cfg,
                           plant_sim=dict(plant, **{'coupling.type': 'free',
                                                    'lockstep.timeout': 20.0,
                                                    'lockstep.wait_subscribers': 2}))
    return Suite(pf, Path(folder) / 'logs' / tag, env, bag_path=Path(folder) / 'bags' / tag,
                 nodes=('plant_sim',))


def static_stiffness_ros(spec: SystemIdSpec, cfg: SystemConfig, folder, env, progress=print):
    """Locked actuator over ROS: plant_sim alone in velocity mode with a stiff PI drive,
    the experiment answering every state with w_ref = 0; each torque through
    SetParameters impact.torque + plant/impact (impact.duration = hold time)."""
    c = cfg.with_values(command_mode='velocity')
    plant = {'sim.drive_gains': 'own', 'sim.drive_kp': 50 * cfg.motion_controller.kp,
             'sim.drive_ki': 50.0, 'impact.duration': HOLD_TIME}
    defl = []
    with _plant_only(folder, 'static', c, plant, env) as suite:
        suite.probe.set_responder('velocity', lambda t: 0.0)
        suite.wait_sim_time(0.2)
        for tau in spec.torques:
            res = suite.probe.set_parameters('plant_sim', {'impact.torque': float(tau)})
            if not all(ok for _, ok, _ in res):
                raise RuntimeError(f'plant_sim rejected impact.torque={tau}: {res}')
            t0 = suite.probe.impact()
            suite.wait_sim_time(t0 + HOLD_TIME)
            a = suite.probe.arrays(t0 + 0.5 * HOLD_TIME, t0 + 0.95 * HOLD_TIME)
            defl.append(float(np.mean(a['th_e'] - a['th_m'])))
            progress(f'  static torque {tau:+g} Nm -> deflection {defl[-1]:.5f} rad')
            suite.wait_sim_time(t0 + HOLD_TIME + 0.05)
    return np.array(spec.torques, float), np.array(defl), suite.bag_summary


def closed_loop_chirp_ros(spec: SystemIdSpec, cfg: SystemConfig, folder, env, progress=print):
    """Velocity-reference chirp over ROS: plant_sim alone in velocity mode (drive loop
    Pm = motion_controller.kp), the experiment publishing w_ref for every state."""
    c = cfg.with_values(command_mode='velocity')
    T = spec.duration

    def w_ref(t):
        return float(spec.amplitude * signal.chirp(min(t, T), spec.f_start_hz, T, spec.f_end_hz,
                                                   method='logarithmic', phi=-90.0))
    with _plant_only(folder, 'chirp', c, {'sim.drive_gains': 'controller'}, env) as suite:
        suite.probe.set_responder('velocity', w_ref)
        last = [0.0]

        def tick(t):
            if t - last[0] >= 5.0:
                last[0] = t
                progress(f'  chirp sim time {t:5.1f} / {T:.1f} s')
        suite.wait_sim_time(T, progress=tick)
        a = suite.probe.arrays(0.0, T)
    t = a['t']
    return t, np.array([w_ref(x) for x in t]), a['w_m'], suite.bag_summary
