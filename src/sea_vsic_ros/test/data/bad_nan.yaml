/**:
  ros__parameters:
    plant: {stiffness: .nan, inertia: 0.00052}
