"""VSIC controller, virtual-environment reference generator, EtherCAT bridge, and the ROS-free numerical core (filters, controllers, passivity analysis) for a series elastic actuator."""
