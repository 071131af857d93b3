# Table 7.1 of the thesis (simulations of mass-spring-damper rendering), n = 1:
# J = 0.00052 kg m^2, B = 0.0111 Nms/rad, K = 252 Nm/rad, Pt = 10 rad/(s Nm),
# Pm = 10 Nms/rad, wa = 400 1/s. Torque P, motion P, no velocity filter; the VE here is
# a spring of 100 Nm/rad (passive: P-P spring rendering is passive for Kref <= K,
# Eqns. 2.2-2.3). Change environment.* for the MSD studies of ch. 7.
/**:
  ros__parameters:
    plant: {stiffness: 252.0, inertia: 0.00052, damping: 0.0111, transmission_ratio: 1.0}
    # 20 kHz: with Pm = 10 and J = 0.00052 the motion-loop pole (B+Pm)/J is 19,250 rad/s;
    # the sampled loop is unstable below about 15 kHz (docs/architecture.md section 1).
    loop: {rate_hz: 20000.0, mode: lockstep}
    command_mode: torque
/**/vsic_controller:
  ros__parameters:
    torque_controller: {type: p, kp: 10.0, ki: 0.0, eta: 1.0, cutoff: 400.0}
    motion_controller: {type: p, kp: 10.0, ki: 0.0}
    velocity_filter: {cutoff: 0.0}
    passivity_guard: enforce
    # continuous: the thesis's continuous-time bounds, which this file illustrates
    # (no dissipation declared; the sampled view: sea-passivity FILE --model sampled)
    passivity_model: continuous
/**/reference_generator:
  ros__parameters:
    environment: {type: spring, stiffness: 100.0, damping: 0.0, mass: 0.0, cutoff: 400.0,
                  filter_stiffness: false}
    passivity_guard: enforce
    passivity_model: continuous
/**/plant_sim:
  ros__parameters:
    coupling: {type: motion_source}
    excitation: {type: sine, amplitude: 0.01, frequency: 6.283185307179586, ramp_time: 0.2}
