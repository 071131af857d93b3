# Thesis Table 3.1 (n = 1): IR-P with filtered velocity, spring Kd = 200.
/**:
  ros__parameters:
    plant: {stiffness: 250.0, inertia: 0.0005, damping: 1.0, transmission_ratio: 1.0}
vsic_controller:
  ros__parameters:
    torque_controller: {type: ir, ki: 3.0, cutoff: 100.0}
    motion_controller: {type: p, kp: 20.0}
    velocity_filter: {cutoff: 100.0}
reference_generator:
  ros__parameters:
    environment: {type: spring, stiffness: 200.0}
