name: fig4_7_leadlag_chirp
kind: excitation
thesis: "Fig. 4.7"
description: >-
  Rendering fidelity of Kvir = 30 Nm/rad with a lead (eta = 0.5) and a lag (eta = 1.5)
  compensator, Pt = 5 rad/(s Nm), wa = 250 1/s; chirp 0.1-15.5 rad/s from an ideal motion source.
notes:
  - "Chirp duration, amplitude and sweep law are not stated; 120 s, 0.05 rad, logarithmic assumed. Kref = 30 (thesis gives rendered Kvir = 30)."
system:
  plant.stiffness: 252.0          # K, ch. 8.1 (R^2 = 0.99)
  plant.inertia: 0.00052          # J motor side, ch. 8.1
  plant.damping: 0.0111           # B motor side, ch. 8.1
  plant.transmission_ratio: 38.1  # n
  motion_controller.type: p
  motion_controller.kp: 0.0576    # Pm, ch. 8.1
  loop.rate_hz: 1000.0
  torque_controller.type: lead_lag
  torque_controller.kp: 5.0
  torque_controller.cutoff: 250.0
  environment.type: spring
  environment.stiffness: 30.0
  # the brake pedal's declared dissipation (config/brake_pedal.yaml, which cites its
  # source): the guard judges the sampled loop against the foot the set is meant for
  passivity_dissipation: 0.1
excitation:
  signal: chirp
  amplitude: 0.05
  omega_start: 0.1
  omega_end: 15.5
  duration: 120.0
  method: logarithmic
  settle_time: 2.0
  cycles_per_window: 2
  cases:
    - {label: "lead eta = 0.5", system: {torque_controller.eta: 0.5}}
    - {label: "lag eta = 1.5", system: {torque_controller.eta: 1.5}}
