"""The ROS-free loop machinery every plant host shares, below both ``nodes/`` (the rclpy
shells) and ``ethercat/`` (the fieldbus bridge).

* :mod:`.cycle` - Cycle, read -> reference -> controller -> supervisor -> write, and its
  two drivers (lockstep, real time);
* :mod:`.supervisor` - PlantSupervisor, the plant-side safety state machine, and
  ``SAFE_COMMAND``;
* :mod:`.loop` - RealtimeLoop (absolute deadlines, optional SCHED_FIFO) and
  ``set_realtime_priority``;
* :mod:`.stats` - LoopStats, what a periodic loop measures about itself;
* :mod:`.baseline` - MachineBaseline, empty 1 kHz loops per CPU beside a run: the
  machine's own lateness, which the timing tests and benchmarks compare with;
* :mod:`.name_lock` - NameLocks, a node name held by one process of the host per domain
  and network namespace (the duplicate check's answer for this host);
* :mod:`.guard_decision` - PassivityGuard, the passivity guard's decision (is a
  parameter set passive; if not, the reason of the refusal);
* :mod:`.guard_worker` - the worker process that decision runs in.

May import: the model and its schema (``config``, ``param_schema``, ``startup``),
``core/`` and ``analysis/``; never ``nodes/``, ``ethercat/`` nor anything of ROS.
"""
