name: fig3_7_pp_spring_filtered
kind: coupled_stability
thesis: "Fig. 3.7"
description: >-
  Coupled stability of spring rendering under P-P VSIC with velocity filtering, four Pt
  gains, coupled to inertias (the most destabilising environment for spring rendering).
notes:
  - "The thesis does not state the four Pt values nor the velocity-filter cut-off; Pt = 2.5/5/7.5/10 rad/(s Nm) and wc = 200 1/s are assumed."
system:
  plant.stiffness: 252.0          # K, ch. 8.1 (R^2 = 0.99)
  plant.inertia: 0.00052          # J motor side, ch. 8.1
  plant.damping: 0.0111           # B motor side, ch. 8.1
  plant.transmission_ratio: 38.1  # n
  motion_controller.type: p
  motion_controller.kp: 0.0576    # Pm, ch. 8.1
  loop.rate_hz: 1000.0
  torque_controller.type: p
  velocity_filter.cutoff: 200.0
  environment.type: spring
  passivity_guard: warn
coupled_stability:
  x: {parameter: torque_controller.kp, values: [2.5, 5.0, 7.5, 10.0]}
  y: {parameter: environment.stiffness, start: 0.0, stop: 400.0, num: 21}
  environments: {type: inertia, values: [0.01, 0.1, 1.0]}
  impact: {torque: 2.0, duration: 0.01}
  settle: 0.2
  record: 2.0
  bound_side: upper
  search:
    thesis_error_pct: 6.0
    thesis_note: "Ch. 3.3: experiments about 6 % more conservative than the theoretical bounds (unmodelled dissipation)."
