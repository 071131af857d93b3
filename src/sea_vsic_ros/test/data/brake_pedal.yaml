# Brake pedal (thesis ch. 8.1): motor-side gains, n = 38.1, 1 kHz.
/**:
  ros__parameters:
    plant:
      stiffness: 252.0
      inertia: 0.00052
      damping: 0.0111
      transmission_ratio: 38.1
    loop:
      rate_hz: 1000.0
vsic_controller:
  ros__parameters:
    torque_controller: {type: p, kp: 10.0}
    motion_controller: {type: p, kp: 0.0576}
    velocity_filter: {cutoff: 0.0}
reference_generator:
  ros__parameters:
    environment:
      type: spring
      stiffness: 100.0
      cutoff: 200.0
