"""EtherCAT bridge for the real pedal.

Layers, bottom up: ``transport`` (the only module importing pysoem), ``cia402`` (drive
power state machine), ``pdo`` (process-data packing and scaling), ``slave_config``
(ICube ethercat_driver_ros2 style slave YAML), ``bus_lifecycle`` (bring-up and
recovery of the bus), ``bridge`` (cyclic logic, watchdogs; ROS-free), ``cycle_thread``
(the standalone bridge's real-time cycle thread), ``soft_slave`` (a software EtherCAT
slave for tests).
"""
