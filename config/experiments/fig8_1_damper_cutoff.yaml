name: fig8_1_damper_cutoff
kind: coupled_stability
thesis: "Fig. 8.1"
description: >-
  Coupled stability of damper rendering Z_D (P-P, Eqn. 5.16) at several roll-off cut-offs wa,
  coupled to springs (most destabilising for damper rendering).
notes:
  - "The cut-off values and Bref range are read off the figure only approximately; wa = 50-300 1/s, Bref 0-8 Nms/rad assumed."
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
  environment.type: damper
  passivity_guard: warn
coupled_stability:
  x: {parameter: environment.cutoff, values: [50.0, 100.0, 150.0, 200.0, 250.0, 300.0]}
  y: {parameter: environment.damping, start: -6.0, stop: 5.0, num: 45}
  environments: {type: spring, values: [10.0, 100.0, 1000.0]}
  impact: {torque: 2.0, duration: 0.01}
  record: 2.0
  bound_side: both
  search:
    # the lower/upper bound here is Bvir = 0 at w -> 0, a band that widens slowly: the
    # heavier the probing inertia (the lower its frequency) the closer the coupled
    # boundary; 2 s windows resolve 12.6 rad/s (m ~ Kvir / w^2)
    window: 2.0
    record: 10.0
    # the upper Bref bound (w* 830-2650 rad/s) is not probeable at 1 kHz. Each column runs
    # at the lowest rate up to rate_hz whose sampled bound is within 2 % of the continuous
    # one (boundary.column_rate): 100 kHz (wa = 50), 500 kHz (100), 1 MHz (150), 2 MHz
    # (200-300; benchmarks/probe_rate.py). 50 ms windows hold 6 periods at w* = 834 rad/s.
    rate_hz: {upper: 2000000.0}
    rate_window: {upper: 0.05}
    thesis_error_pct: 7.4
    thesis_note: "Ch. 8.2.1: average error 7.4 %."
