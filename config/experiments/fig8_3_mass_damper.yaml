name: fig8_3_mass_damper
kind: coupled_stability
thesis: "Fig. 8.3"
description: >-
  Coupled stability of parallel mass-damper rendering Z_MD (Eqns. 5.35, 5.37),
  wa = 150 1/s, Pm = 0.0176 Nms/rad, coupled to inertias.
notes:
  - "Environments: inertias, not the springs the thesis names for mass rendering. Where Re Z(jw) < 0 for this set-up (w ~ 50 1/s below the lower bound, ~100-150 1/s above the upper) the analysis library puts Im Z < 0: the port is spring-like there and the environment that cancels it is an inertia m = -Im Z / w, about 0.01-0.05 kg m^2. Springs of 10-1000 Nm/rad left the map stable down to Mref = -0.185 and above the upper bound (46.5 % boundary error); these inertias find both bounds."
  - "Bref levels and the Mref range assumed. The analysis library puts the passive Mref range of this set-up at about (-0.15, 0) kg m^2 (Mref is the reference, the thesis plots rendered Mvir), so the grid spans negative references."
system:
  plant.stiffness: 252.0          # K, ch. 8.1 (R^2 = 0.99)
  plant.inertia: 0.00052          # J motor side, ch. 8.1
  plant.damping: 0.0111           # B motor side, ch. 8.1
  plant.transmission_ratio: 38.1  # n
  motion_controller.type: p
  loop.rate_hz: 1000.0
  motion_controller.kp: 0.0176    # Pm, ch. 8.2.3 (system id in ch. 8.1 used 0.0576)
  torque_controller.type: p
  torque_controller.kp: 10.0
  environment.type: mass_damper
  environment.cutoff: 150.0
  passivity_guard: warn
coupled_stability:
  x: {parameter: environment.damping, values: [0.5, 1.0, 1.8, 2.5, 3.5]}
  y: {parameter: environment.mass, start: -0.2, stop: 0.02, num: 45}   # 0.005 kg m^2 steps
  environments: {type: inertia, values: [0.005, 0.01, 0.02, 0.03, 0.05, 0.08]}   # kg m^2
  impact: {torque: 2.0, duration: 0.01}
  record: 2.0
  bound_side: both
  search:
    # the upper Mref bounds of Bref = 0.5 / 1 (w* 855 / 395 rad/s) are not probeable at
    # 1 kHz; at 100 kHz the sampled bound of Bref = 1 is 1.4 % from the continuous one
    # (Bref = 0.5: a bound of 7e-5 kg m^2, ~0 against the 0.011 kg m^2 y scale)
    rate_hz: {upper: 100000.0}
    rate_window: {upper: 0.1}
    thesis_error_pct: 8.89
    thesis_note: "Ch. 8.2.3: average error 8.89 %."
