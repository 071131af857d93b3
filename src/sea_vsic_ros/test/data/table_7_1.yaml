# Thesis Table 7.1 (n = 1, wa = 400 1/s): mass-spring-damper rendering, P-P control.
/**:
  ros__parameters:
    plant:
      stiffness: 252.0
      inertia: 0.00052
      damping: 0.0111
      transmission_ratio: 1.0
    loop:
      rate_hz: 1000.0
vsic_controller:
  ros__parameters:
    torque_controller: {type: p, kp: 10.0}
    motion_controller: {type: p, kp: 10.0}
    velocity_filter: {cutoff: 0.0}
    passivity_model: continuous
reference_generator:
  ros__parameters:
    environment:
      type: mass_spring_damper
      stiffness: 0.0
      damping: 0.0
      mass: 0.0
      cutoff: 400.0
      filter_stiffness: false
