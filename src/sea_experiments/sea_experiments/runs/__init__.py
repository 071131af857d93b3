"""Orchestration: experiments that run the node suite (over ROS or on the batch
simulator) and the pieces they share -- the params writer (``params_file``), the probe
(``probe``), the bag recorder process (``recorder``), the suite bring-up and its
watchdog (``suite``), the operator's steps (``operator``) and the DDS domain locks
(``domains``). The math they call is ROS-free and lives in ``sea_experiments.analysis``.
"""
