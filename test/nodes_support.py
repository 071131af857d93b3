"""Shared helpers of the node integration tests: the probe the experiments use
(``sea_experiments.runs.probe.Probe``), an rclpy node that lives in the test process
(the "fourth process" next to the three nodes)."""

from sea_experiments.runs.probe import NS, PARAMETER_SERVICES, Probe, param_msg

__all__ = ['NS', 'PARAMETER_SERVICES', 'Probe', 'param_msg']
