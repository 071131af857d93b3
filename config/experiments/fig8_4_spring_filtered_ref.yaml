name: fig8_4_spring_filtered_ref
kind: coupled_stability
thesis: "Fig. 8.4"
description: >-
  Coupled stability of spring rendering with low-pass filtered end-effector position
  (Z_FS, Eqn. 5.2, G_k = G) at several filter cut-offs, coupled to inertias.
notes:
  - "Cut-off values and Kref range assumed."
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
  environment.type: spring
  environment.filter_stiffness: true
  passivity_guard: warn
coupled_stability:
  x: {parameter: environment.cutoff, values: [50.0, 100.0, 150.0, 200.0, 300.0]}
  y: {parameter: environment.stiffness, start: 0.0, stop: 400.0, num: 21}
  environments: {type: inertia, values: [0.01, 0.1, 1.0]}
  impact: {torque: 2.0, duration: 0.01}
  record: 2.0
  bound_side: upper
  search:
    # the lower/upper bound here is Bvir = 0 at w -> 0, a band that widens slowly: the
    # heavier the probing inertia (the lower its frequency) the closer the coupled
    # boundary; 2 s windows resolve 12.6 rad/s (m ~ Kvir / w^2)
    window: 2.0
    record: 10.0
    thesis_error_pct: 9.1
    thesis_note: "Ch. 8.2.4: average error 9.1 %."
