"""ROS-free SEA plant simulator: plant + drive, environments, trajectories, batch sweeps.

Output-side convention throughout (th_m = motor angle / n), the same as
``sea_vsic_ros.core``.
"""

from .batch import BatchSimulator  # noqa: F401
from .closed_loop import ClosedLoop  # noqa: F401
from .environments import (Environment, Free, HumanArm, Inertia,  # noqa: F401
                           LinearEnvironment, MassSpringDamper, MotionSource, Spring,
                           most_destabilizing)
from .plant import CoupledModel, Measurement, PlantOptions, PlantSimulator  # noqa: F401
from .trajectories import Chirp, Hold, Sine, SteppedSine, Trajectory  # noqa: F401
