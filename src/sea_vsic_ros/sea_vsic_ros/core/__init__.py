"""ROS-free real-time core of sea_vsic: discrete blocks, VE reference generator, VSIC step.

* :mod:`.discrete` - the one discretisation of every block (pure functions of params, Ts);
* :mod:`.blocks` - ``DiscreteFilter``, the stepping form of those coefficients;
* :mod:`.reference` - ``ReferenceGenerator`` (VE Z_d: th_e -> tau_d);
* :mod:`.controller` - ``VSICController``, ``ControllerLimits``, ``ControllerOutput``;
* :mod:`.plant_model` - the linear SEA model and its exact ZOH/FOH discretisation.

Side convention: all positions, torques and limits are at the OUTPUT (pedal) side
(th_m = motor angle / n); gains in ``SystemConfig`` are motor-side and mapped with
``SystemConfig.output_side()``.
"""

from . import discrete  # noqa: F401
from .blocks import DiscreteFilter  # noqa: F401
from .controller import ControllerLimits, ControllerOutput, VSICController  # noqa: F401
from .discrete import DiscreteTF, DiscretisationError  # noqa: F401
from .reference import ReferenceGenerator  # noqa: F401
