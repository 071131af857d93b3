/**:
  ros__parameters:
    plant: {stiffness: 252.0, inertia: -0.00052, damping: 0.0111, transmission_ratio: 1.0}
