name: fig8_2_voigt
kind: coupled_stability
thesis: "Fig. 8.2"
description: >-
  Coupled stability of Voigt-model rendering Z_SD (Eqns. 5.22, 5.23), wa = 200 1/s:
  passive Bref range at several Kref levels.
notes:
  - "Kref levels and Bref range assumed (figure axes not recoverable from the text). The grid spans the analysis library's passive Bref range, about (-4.5, 0.5) at Kref = 0 in 0.1 Nms/rad steps."
  - "The upper Bref bound is violated first near w = 1160 1/s, where the destabilising inertia (-Im Z / w) is about 2e-4 kg m^2. At 1 kHz that frequency is a third of Nyquist: a 2e-4 kg m^2 inertia is unstable at every Bref (sampling, not the VE), and with 1e-3 kg m^2 the simulated upper boundary is at Bref ~ 0, below the continuous bound (batch: 94 % upper, 8.4 % lower boundary error). The sampled-loop model (--sampled-theory) finds no passive Bref at all at 1 kHz, as Colgate's condition predicts for this little physical damping."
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
  y: {parameter: environment.damping, start: -5.0, stop: 1.0, num: 61}
  environments: {type: inertia, values: [0.001, 0.01, 0.1, 1.0]}
  impact: {torque: 2.0, duration: 0.01}
  record: 2.0
  bound_side: both
  search:
    # the lower/upper bound here is Bvir = 0 at w -> 0, a band that widens slowly: the
    # heavier the probing inertia (the lower its frequency) the closer the coupled
    # boundary; 2 s windows resolve 12.6 rad/s (m ~ Kvir / w^2)
    window: 2.0
    record: 10.0
    # the upper Bref bound (w* 2250-2600 rad/s) is not probeable at 1 kHz. Each column runs
    # at the lowest rate up to rate_hz whose sampled bound is within 2 % of the continuous
    # one: 1 MHz (Kref = 150), 2 MHz (0-100; benchmarks/probe_rate.py). Its coupled modes
    # change their growth rate by only ~0.02-0.04 1/s per unit y / y_b there, so the
    # search's 0.005 1/s threshold would put the boundary 14-23 % inside; the search lowers
    # it per column from the simulator's own predicted rates (boundary.tune_criteria)
    rate_hz: {upper: 2000000.0}
    rate_window: {upper: 0.1}
    thesis_error_pct: 7.11
    thesis_note: "Ch. 8.2.2: average error 7.11 %."
