name: fig4_6_leadlag_kvir_eta
kind: coupled_stability
thesis: "Fig. 4.6"
description: >-
  Kvir-eta map of spring rendering with a lead/lag torque compensator
  Pt (s + eta wa)/(s + wa), Pt = 12 rad/(s Nm), wa = 200 1/s, coupled to inertias.
notes:
  - "The thesis plots rendered Kvir; the grid sweeps the reference Kref (environment.stiffness)."
system:
  plant.stiffness: 252.0          # K, ch. 8.1 (R^2 = 0.99)
  plant.inertia: 0.00052          # J motor side, ch. 8.1
  plant.damping: 0.0111           # B motor side, ch. 8.1
  plant.transmission_ratio: 38.1  # n
  motion_controller.type: p
  motion_controller.kp: 0.0576    # Pm, ch. 8.1
  loop.rate_hz: 1000.0
  torque_controller.type: lead_lag
  torque_controller.kp: 12.0
  torque_controller.cutoff: 200.0
  environment.type: spring
  passivity_guard: warn
coupled_stability:
  x: {parameter: torque_controller.eta, values: [0.25, 0.5, 0.75, 1.0, 1.25, 1.5, 1.75, 2.0, 2.25, 2.5]}
  y: {parameter: environment.stiffness, start: 0.0, stop: 350.0, num: 15}
  environments: {type: inertia, values: [0.01, 0.1, 1.0]}
  impact: {torque: 2.0, duration: 0.01}
  record: 2.0
  bound_side: upper
  search:
    # eta <= 0.75: Re Z < 0 first near 250-350 rad/s, where the sampled loop's bound is
    # 1.2-1.4 % from the continuous one (those columns use the sampled bound); should a
    # column not be probeable at 1 kHz it runs at 10 kHz
    rate_hz: {upper: 10000.0}
    thesis_error_pct: 10.8
    thesis_note: "Ch. 4.4: 10.8 % for the upper bound of Kvir (2.96 % for the upper bound of eta)."
