"""Experiment orchestration for SEA/VSIC: coupled stability, chirp and stepped-sine excitation, system identification, rosbag2 recording and reports."""
