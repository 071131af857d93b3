"""Simulated SEA haptic brake pedal (plant, drive and coupled environments) as a ROS 2 node."""
