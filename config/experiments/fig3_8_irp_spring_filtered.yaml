name: fig3_8_irp_spring_filtered
kind: coupled_stability
thesis: "Fig. 3.8"
description: >-
  Coupled stability of spring rendering under IR-P VSIC (integral with roll-off, Prop. 3.2)
  with velocity filtering, for B = 0.011, 0.22 and 0.44 Nms/rad (added plant damping).
notes:
  - "The It values, the roll-off wc and the filter cut-off are not stated; It = 2..10 rad/(s Nm), wc = 200 1/s assumed. The thesis gives B = 0.22/0.44 without saying motor side; taken motor side here."
system:
  plant.stiffness: 252.0          # K, ch. 8.1 (R^2 = 0.99)
  plant.inertia: 0.00052          # J motor side, ch. 8.1
  plant.damping: 0.0111           # B motor side, ch. 8.1
  plant.transmission_ratio: 38.1  # n
  motion_controller.type: p
  motion_controller.kp: 0.0576    # Pm, ch. 8.1
  loop.rate_hz: 1000.0
  torque_controller.type: ir
  torque_controller.cutoff: 200.0
  velocity_filter.cutoff: 200.0
  environment.type: spring
  passivity_guard: warn
coupled_stability:
  series: {parameter: plant.damping, values: [0.0111, 0.22, 0.44]}
  x: {parameter: torque_controller.ki, values: [2.0, 4.0, 6.0, 8.0, 10.0]}
  y: {parameter: environment.stiffness, start: 0.0, stop: 400.0, num: 21}
  environments: {type: inertia, values: [0.01, 0.1, 1.0]}
  impact: {torque: 2.0, duration: 0.01}
  record: 2.0
  bound_side: both
  search:
    # the upper (Bvir = 0 at w -> 0) bound is probed best by the heaviest inertia the
    # windows resolve: 0.5 s windows reach down to 50 rad/s
    window: 0.5
    record: 3.0
    # the lower (IR-P) bound: Re Z < 0 first at 600-3100 rad/s, up to Nyquist at 1 kHz
    rate_hz: {lower: 10000.0}
    # near the lower (IR-P) bound passive points decay at ~0.001-0.01 1/s with the
    # light designed inertias (Kref = 250, m = 1.25e-4: -0.0008 1/s), below the default
    # 0.005 1/s: the noise-free batch record resolves 0.0005 1/s
    min_decay_rate: 0.0005
    thesis_note: "Ch. 3.3 states no number for Fig. 3.8."
