# Parallel mass-damper rendering (thesis ch. 5.6, Cor. 5.7). Passive ranges here: Mref in
# [-0.058, 0.0010], Bref in [-4.54, 0.364].
# Plant: the brake pedal of ch. 8.1 (gains motor side, n = 38.1), 1 kHz. Ranges: passive
# interval of one parameter with the others fixed (continuous model, sea-passivity).
/**:
  ros__parameters:
    plant: {stiffness: 252.0, inertia: 0.00052, damping: 0.0111, transmission_ratio: 38.1}
    loop: {rate_hz: 1000.0, mode: lockstep}
    command_mode: torque
/**/vsic_controller:
  ros__parameters:
    torque_controller: {type: p, kp: 10.0, ki: 0.0, eta: 1.0, cutoff: 200.0}
    motion_controller: {type: p, kp: 0.0576, ki: 0.0}
    velocity_filter: {cutoff: 0.0}
    limits: {torque: 100.0, velocity: 50.0, deflection: 0.5}
    passivity_guard: enforce
    # continuous: the thesis's continuous-time bounds, which this file illustrates
    # (no dissipation declared; the sampled view: sea-passivity FILE --model sampled)
    passivity_model: continuous
/**/reference_generator:
  ros__parameters:
    environment: {type: mass_damper, stiffness: 0.0, damping: 0.2, mass: 0.0005,
                  cutoff: 200.0, filter_stiffness: false}
    passivity_guard: enforce
    passivity_model: continuous
/**/plant_sim:
  ros__parameters:
    coupling: {type: motion_source}
    excitation: {type: sine, amplitude: 0.01, frequency: 6.283185307179586, ramp_time: 0.2}
