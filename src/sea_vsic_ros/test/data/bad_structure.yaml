/**:
  ros__parameters:
    torque_controller: {type: pid, kp: 10.0}
