"""ROS-free real-time core of sea_vsic: discrete blocks, VE reference generator, VSIC step.

``discrete`` holds the one discretisation of every block (pure functions of params, Ts).
"""

from . import discrete  # noqa: F401
