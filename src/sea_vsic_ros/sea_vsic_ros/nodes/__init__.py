"""ROS 2 node shells of sea_vsic and the helpers they share.

* :mod:`.contract` - topics, services, QoS and message builders/validators (the plant-side
  contract shared by ``plant_sim`` and the EtherCAT bridge);
* :mod:`.params` - ParamSpec / ParameterManager (descriptors, validation, staging);
* :mod:`.guard` - passivity guard, peer-parameter tracking and the joint check of the
  controller + reference-generator pair (JointGuard / JointGuardClient);
* :mod:`.trust` - message trust on the loop topics (stamp rules, publisher watch);
* :mod:`.diagnostics` - LoopStats and the 1 Hz /diagnostics publisher;
* :mod:`.timing` - RealtimeLoop (absolute deadlines) and ``run_node``;
* :mod:`.loopnode` - LoopNode, the base class of the loop nodes;
* :mod:`.core_adapter` - flat parameters -> core objects;
* :mod:`.vsic_controller`, :mod:`.reference_generator` - the node executables;
* :mod:`.supervisor` - PlantSupervisor, the plant-side safety state machine (ROS-free);
* :mod:`.cycle` - Cycle, read -> reference -> controller -> supervisor -> write (ROS-free);
* :mod:`.composed` - ``sea_suite``: the three nodes in one process, one cycle thread;
* :mod:`.guard_worker` - the passivity guard's exact test in a worker process.
"""
