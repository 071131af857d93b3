"""ROS 2 node shells of sea_vsic and the ROS helpers they share (the ROS-free loop
machinery they run is ``runtime/``).

* :mod:`.contract` - topics, services, QoS and message builders/validators (the plant-side
  contract shared by ``plant_sim`` and the EtherCAT bridge);
* :mod:`.params` - ParamSpec / ParameterManager (descriptors, validation, staging);
* :mod:`.guard` - the passivity guard's node side (the mixin), with :mod:`.guard_peers`
  (the peer's parameters) and :mod:`.guard_joint` (the joint check of the controller +
  reference-generator pair); the decision itself is ``runtime.guard_decision``;
* :mod:`.trust` - message trust on the loop topics (stamp rules, publisher watch);
* :mod:`.diagnostics` - the 1 Hz /diagnostics publisher;
* :mod:`.timing` - executors, the stop handler and ``run_node``;
* :mod:`.loopnode` - LoopNode, the base class of the loop nodes;
* :mod:`.core_adapter` - flat parameters -> core objects;
* :mod:`.vsic_controller`, :mod:`.reference_generator` - the node executables, on their
  shared base :mod:`.answering`;
* :mod:`.composed` - the composed suite: the three nodes in one process, one cycle thread;
* :mod:`.outbox` - the composed suite's publisher thread;
* :mod:`.composed_ethercat` - the composed suite with the EtherCAT bridge as the plant;
* :mod:`.sea_suite` - the ``sea_suite`` executable's entry point (``--plant sim|ethercat``).
"""
