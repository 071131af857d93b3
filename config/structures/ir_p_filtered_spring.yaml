# IR-P spring rendering with filtered velocity (thesis ch. 3.1, Prop. 3.2): torque IR It
# wc/(s+wc), motion P, velocity filter wc/(s+wc). Passive ranges (continuous, analysis
# library): It in [0, 0.161], IR cutoff in [0.19, 161] rad/s.
# Plant: the brake pedal of ch. 8.1 (gains motor side, n = 38.1), 1 kHz. Ranges: passive
# interval of one parameter with the others fixed (continuous model, sea-passivity).
/**:
  ros__parameters:
    plant: {stiffness: 252.0, inertia: 0.00052, damping: 0.0111, transmission_ratio: 38.1}
    loop: {rate_hz: 1000.0, mode: lockstep}
    command_mode: torque
/**/vsic_controller:
  ros__parameters:
    torque_controller: {type: ir, kp: 10.0, ki: 0.1, eta: 1.0, cutoff: 100.0}
    motion_controller: {type: p, kp: 0.0576, ki: 0.0}
    velocity_filter: {cutoff: 100.0}
    limits: {torque: 100.0, velocity: 50.0, deflection: 0.5}
    passivity_guard: enforce
    # continuous: the thesis's continuous-time bounds, which this file illustrates
    # (no dissipation declared; the sampled view: sea-passivity FILE --model sampled)
    passivity_model: continuous
/**/reference_generator:
  ros__parameters:
    environment: {type: spring, stiffness: 100.0, damping: 0.0, mass: 0.0,
                  cutoff: 200.0, filter_stiffness: false}
    passivity_guard: enforce
    passivity_model: continuous
/**/plant_sim:
  ros__parameters:
    coupling: {type: motion_source}
    excitation: {type: sine, amplitude: 0.01, frequency: 6.283185307179586, ramp_time: 0.2}
