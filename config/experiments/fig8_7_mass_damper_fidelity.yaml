name: fig8_7_mass_damper_fidelity
kind: excitation
thesis: "Fig. 8.7"
description: >-
  Parallel mass-damper rendering fidelity: Mvir = 0 with Bvir = 3.5 and Mvir = 0.176 kg m^2
  with Bvir = 1.8 Nms/rad; Pm = 0.01 Nms/rad, wa = 150 1/s.
notes:
  - "Frequencies assumed; reference values set equal to the rendered values quoted."
system:
  plant.stiffness: 252.0          # K, ch. 8.1 (R^2 = 0.99)
  plant.inertia: 0.00052          # J motor side, ch. 8.1
  plant.damping: 0.0111           # B motor side, ch. 8.1
  plant.transmission_ratio: 38.1  # n
  motion_controller.type: p
  loop.rate_hz: 1000.0
  motion_controller.kp: 0.01    # Pm, ch. 8.3 (system id in ch. 8.1 used 0.0576)
  torque_controller.type: p
  torque_controller.kp: 10.0
  environment.type: mass_damper
  environment.cutoff: 150.0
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
    - {label: "Mvir = 0, Bvir = 3.5", system: {environment.mass: 0.0, environment.damping: 3.5}}
    - {label: "Mvir = 0.176, Bvir = 1.8", system: {environment.mass: 0.176, environment.damping: 1.8}}
