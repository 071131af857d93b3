name: ch8_1_system_id
kind: system_id
thesis: "ch. 8.1 / 4.5.1 / 3.3"
description: >-
  Static stiffness from pre-determined torques on the locked actuator, and J, B from a
  closed-loop 0.01-10 Hz velocity chirp under the P motion controller Pm = 0.0576 Nms/rad.
notes:
  - "Applying the static torques needs an external load (hardware: prompted; simulator: the plant's impact/load service)."
system:
  plant.stiffness: 252.0          # K, ch. 8.1 (R^2 = 0.99)
  plant.inertia: 0.00052          # J motor side, ch. 8.1
  plant.damping: 0.0111           # B motor side, ch. 8.1
  plant.transmission_ratio: 38.1  # n
  motion_controller.type: p
  motion_controller.kp: 0.0576    # Pm, ch. 8.1
  loop.rate_hz: 1000.0
  command_mode: velocity
system_id:
  static_stiffness: {torques: [-6.0, -4.0, -2.0, 0.0, 2.0, 4.0, 6.0]}
  closed_loop: {f_start_hz: 0.01, f_end_hz: 10.0, duration: 60.0, amplitude: 1.0}
  output_params: identified_params.yaml
