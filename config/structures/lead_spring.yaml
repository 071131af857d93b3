# Spring rendering with a lead compensator (thesis ch. 4.1, Prop. 4.1): C_t = Pt (s + eta
# wa)/(s + wa), eta = 0.5 (as in ch. 4.5). Passive eta range here: [0, 1.71].
# Plant: the brake pedal of ch. 8.1 (gains motor side, n = 38.1), 1 kHz. Ranges: passive
# interval of one parameter with the others fixed (continuous model, sea-passivity).
/**:
  ros__parameters:
    plant: {stiffness: 252.0, inertia: 0.00052, damping: 0.0111, transmission_ratio: 38.1}
    loop: {rate_hz: 1000.0, mode: lockstep}
    command_mode: torque
/**/vsic_controller:
  ros__parameters:
    torque_controller: {type: lead_lag, kp: 10.0, ki: 0.0, eta: 0.5, cutoff: 200.0}
    motion_controller: {type: p, kp: 0.0576, ki: 0.0}
    velocity_filter: {cutoff: 0.0}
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
