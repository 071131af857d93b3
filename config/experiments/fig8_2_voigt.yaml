name: fig8_2_voigt
kind: coupled_stability
thesis: "Fig. 8.2"
description: >-
  Coupled stability of Voigt-model rendering Z_SD (Eqns. 5.22, 5.23), wa = 200 1/s:
  passive Bref range at several Kref levels.
notes:
  - "Kref levels and Bref range assumed (figure axes not recoverable from the text)."
system:
  plant.stiffness: 252.0          # K, ch. 8.1 (R^2 = 0.99)
  plant.inertia: 0.00052          # J motor side, ch. 8.1
  plant.damping: 0.0111           # B motor side, ch. 8.1
  plant.transmission_ratio: 38.1  # n
  motion_controller.type: p
  motion_controller.kp: 0.0576    # Pm, ch. 8.1
  loop.rate_hz: 1000.0
  torque_controller.type: p
  torque_controller.kp: 10.0
  environment.type: voigt
  environment.cutoff: 200.0
  passivity_guard: warn
coupled_stability:
  x: {parameter: environment.stiffness, values: [0.0, 25.0, 50.0, 100.0, 150.0]}
  y: {parameter: environment.damping, start: -2.0, stop: 8.0, num: 21}
  environments: {type: inertia, values: [0.01, 0.1, 1.0]}
  impact: {torque: 2.0, duration: 0.01}
  record: 2.0
  bound_side: both
