name: fig8_5_damper_fidelity
kind: excitation
thesis: "Fig. 8.5"
description: Damper rendering fidelity at nine frequencies, Bvir = 4.35 and 1.95 Nms/rad.
notes:
  - "The nine frequencies are not stated (1-15.5 rad/s assumed). Bvir is the rendered low-frequency damping (beta + Bref alpha)/(alpha + 1); Bref = Bvir is used here."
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
    - {label: "Bvir = 4.35", system: {environment.damping: 4.35}}
    - {label: "Bvir = 1.95", system: {environment.damping: 1.95}}
