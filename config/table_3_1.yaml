# Table 3.1 of the thesis (numerical simulations for noise attenuation, ch. 3), n = 1:
# J = 0.0005 kg m^2, B = 1 Nms/rad, K = 250 Nm/rad, "Pt or It" = 3 rad/(s Nm),
# Pm = 20 Nms/rad, Kd = 200 Nm/rad. Structure: IR-P with filtered velocity (ch. 3.1;
# It wc/(s+wc), velocity filter wc/(s+wc)), wc = 100 1/s (the cut-off of the ch. 3.3
# experiments). For P-P, set torque_controller.type: p and kp: 3.0.
# Passive Kref range with these values (continuous, analysis library): [166.7, 227.1].
# 20 kHz: (B+Pm)/J = 42,000 rad/s; the sampled loop is unstable at 1 kHz.
/**:
  ros__parameters:
    plant: {stiffness: 250.0, inertia: 0.0005, damping: 1.0, transmission_ratio: 1.0}
    loop: {rate_hz: 20000.0, mode: lockstep}
    command_mode: torque
/**/vsic_controller:
  ros__parameters:
    torque_controller: {type: ir, kp: 3.0, ki: 3.0, eta: 1.0, cutoff: 100.0}
    motion_controller: {type: p, kp: 20.0, ki: 0.0}
    velocity_filter: {cutoff: 100.0}
    limits: {torque: 100.0, velocity: 50.0, deflection: 0.5}
    passivity_guard: enforce
    # continuous: the thesis's continuous-time bounds, which this file illustrates
    # (no dissipation declared; the sampled view: sea-passivity FILE --model sampled)
    passivity_model: continuous
/**/reference_generator:
  ros__parameters:
    environment: {type: spring, stiffness: 200.0, damping: 0.0, mass: 0.0, cutoff: 0.0,
                  filter_stiffness: false}
    passivity_guard: enforce
    passivity_model: continuous
/**/plant_sim:
  ros__parameters:
    coupling: {type: motion_source}
    excitation: {type: sine, amplitude: 0.01, frequency: 6.283185307179586, ramp_time: 0.2}
