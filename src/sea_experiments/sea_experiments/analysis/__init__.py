"""The experiments' math, ROS-free: plant identification (``sysid``), frequency-response
estimation from excitation data (``fitting``), coupled-stability classification and
boundary comparison (``stability``). The runs that produce the data and call these are
in ``sea_experiments.runs``."""
