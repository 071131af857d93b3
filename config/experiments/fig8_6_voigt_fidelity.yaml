name: fig8_6_voigt_fidelity
kind: excitation
thesis: "Fig. 8.6"
description: Voigt rendering fidelity, Kvir = 25 Nm/rad with Bvir = 5.94 and 2.2 Nms/rad, Pt = 7 rad/(s Nm).
notes:
  - "Frequencies assumed; reference values set equal to the rendered values quoted."
system:
  plant.stiffness: 252.0          # K, ch. 8.1 (R^2 = 0.99)
  plant.inertia: 0.00052          # J motor side, ch. 8.1
  plant.damping: 0.0111           # B motor side, ch. 8.1
  plant.transmission_ratio: 38.1  # n
  motion_controller.type: p
  motion_controller.kp: 0.0576    # Pm, ch. 8.1
  loop.rate_hz: 1000.0
  torque_controller.type: p
  torque_controller.kp: 7.0
  environment.type: voigt
  environment.stiffness: 25.0
  environment.cutoff: 200.0
  # the brake pedal's declared dissipation (config/brake_pedal.yaml, which cites its
  # source): the guard judges the sampled loop against the foot the set is meant for
  passivity_dissipation: 0.1
excitation:
  signal: stepped_sine
  amplitude: 0.05
  omegas: [1.0, 1.4, 2.0, 2.8, 4.0, 5.6, 8.0, 11.2, 15.5]
  periods: 5
  settle_periods: 2
  cases:
    - {label: "Bvir = 5.94", system: {environment.damping: 5.94}}
    - {label: "Bvir = 2.2", system: {environment.damping: 2.2}}
