name: fig3_9_null_pp_stepped_sine
kind: excitation
thesis: "Fig. 3.9"
description: >-
  Null-impedance rendering under P-P VSIC with velocity filtering, Pt = 5 rad/(s Nm),
  Pm = 0.005 and 0.01 Nms/rad; 11 sine frequencies 0.3-6.28 rad/s from an ideal velocity source.
notes:
  - "Filter cut-off and sine amplitude are not stated; wc = 200 1/s and 0.05 rad assumed; frequencies log-spaced."
system:
  plant.stiffness: 252.0          # K, ch. 8.1 (R^2 = 0.99)
  plant.inertia: 0.00052          # J motor side, ch. 8.1
  plant.damping: 0.0111           # B motor side, ch. 8.1
  plant.transmission_ratio: 38.1  # n
  motion_controller.type: p
  motion_controller.kp: 0.0576    # Pm, ch. 8.1
  loop.rate_hz: 1000.0
  torque_controller.type: p
  torque_controller.kp: 5.0
  velocity_filter.cutoff: 200.0
  environment.type: "null"
  # the brake pedal's declared dissipation (config/brake_pedal.yaml, which cites its
  # source): the guard judges the sampled loop against the foot the set is meant for
  passivity_dissipation: 0.1
excitation:
  signal: stepped_sine
  amplitude: 0.05
  omegas: [0.3, 0.405, 0.546, 0.737, 0.994, 1.341, 1.809, 2.440, 3.291, 4.440, 6.28]
  periods: 5
  settle_periods: 2
  cases:
    - {label: "Pm = 0.01 Nms/rad", system: {motion_controller.kp: 0.01}}
    - {label: "Pm = 0.005 Nms/rad", system: {motion_controller.kp: 0.005}}
