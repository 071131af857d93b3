"""Which clock each part of a node runs on (the suite's one time rule).

* **Stamps** (``plant/state``, and the answers that carry the stamp of the state they
  answer: ``reference/torque``, ``controller/command``) are the plant's sample time:
  in lockstep ``k * Ts``, which the plant also publishes on ``/clock``; in real time the
  system clock at the sample's deadline (the EtherCAT bridge: the system clock at the
  exchange). So with ``use_sim_time`` true in lockstep (``sim.launch.py`` sets it there)
  and false in real time, every node's ROS time (``get_clock().now()``, the
  ``/diagnostics`` header) is the time base of the stamps it sees.
* **Housekeeping** (connection watch, peer-parameter retries, the 1 Hz diagnostics,
  lockstep re-send and time-outs, real-time start-up, the recorder's QoS check) runs on
  the steady clock: it must tick whether or not ``/clock`` moves (``/clock`` only moves
  once the suite is connected and running, so ROS-time timers would deadlock lockstep
  under ``use_sim_time``; a wall-clock jump must not fire or stall a watchdog).
* **Measurements** (periods, latencies, watchdogs) use ``time.monotonic_ns``.
"""

from __future__ import annotations

from typing import Callable

from rclpy.clock import Clock, ClockType

_STEADY = None


def steady_clock() -> Clock:
    global _STEADY
    if _STEADY is None:
        _STEADY = Clock(clock_type=ClockType.STEADY_TIME)
    return _STEADY


def steady_timer(node, period_s: float, callback: Callable[[], None], **kwargs):
    """``node.create_timer`` on the steady clock: ticks with or without ``/clock``."""
    return node.create_timer(period_s, callback, clock=steady_clock(), **kwargs)
