# Parameters of the ethercat_bridge node for the brake pedal (use after brake_pedal.yaml:
#   --params-file config/brake_pedal.yaml --params-file config/ethercat/brake_pedal_ethercat.yaml).
# On hardware the bridge owns the clock: every node runs in real time.
/**:
  ros__parameters:
    loop: {rate_hz: 1000.0, mode: realtime}
/**/ethercat_bridge:
  ros__parameters:
    ethercat:
      # interface: the EtherCAT port of the PC. REQUIRED and deliberately not set here:
      # the bridge refuses to start without it. EtherCAT frames are layer-2
      # broadcasts; on a LAN port they reach every host of that network. Find the port
      # with `ip link`: it is the interface whose link goes UP when the drive is
      # powered, and `ip addr show <port>` lists no global inet/inet6 address on it.
      # Give it with -p ethercat.interface:=<port> (a key written in this node section
      # would win over -p: ROS 2 gives a node-specific key precedence), or uncomment:
      # interface: enp3s0
      # A port with a global IP address or the default route is refused unless
      # allow_addressed_interface is true (-p ethercat.allow_addressed_interface:=true).
      slave_config: config/ethercat/sea_pedal_drive.yaml
      slave_position: 0
      wkc_miss_limit: 3
      al_check_period: 0.1
      enable_timeout: 0.5
      enable_ramp: 0.2             # command limit ramps 0 -> safety.max_* after enable
      recovery_min_interval: 0.5
      recovery_max_attempts: 6
      reconfigure_attempts: 2
      bring_up_attempts: 3         # bus error / short PDO mapping at start-up -> again
      rt_priority: 80              # SCHED_FIFO for the cycle thread (root / CAP_SYS_NICE)
    # the plant-side supervisor (the simulator's names, sea_vsic_ros/parameters.yaml;
    # limits.* is the controller's own output saturation)
    watchdog: {timeout: 0.02}      # 20 missed cycles -> safe state
    safety: {max_torque: 30.0, max_velocity: 50.0, max_deflection: 0.3,
             max_torque_rate: 5.0e4}
