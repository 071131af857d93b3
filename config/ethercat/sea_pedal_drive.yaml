# Slave config of the SEA brake pedal drive (CiA 402), ICube ethercat_driver_ros2 conventions.
# The vendor/product ids are those of the project's software slave
# (sea_vsic_ros.ethercat.soft_slave); for the real drive put its ESI identity here.
# Scaling (ICube): state = factor * raw + offset; raw command = factor * command + offset.
# All interfaces are MOTOR side SI units; the bridge applies the transmission ratio n.
#   motor encoder 8192 counts/rev -> 2*pi/8192 = 7.669903939428206e-4 rad/count
#   torque in per mille of rated torque 0x6076 = 0.5 Nm -> 5e-4 Nm per unit, 2000 units/Nm
#   cross-flexure linear encoder: 1e-5 rad of deflection per count (thesis ch. 8: the
#   pedal reads the spring deflection with a linear encoder)
vendor_id: 0x00000de5
product_id: 0x5ea40201
revision_id: 0x00010000
assign_activate: 0x0000        # free run, no distributed clocks
auto_fault_reset: false        # faults are reset only by an explicit enable request
sm_watchdog_ms: 100.0          # process-data watchdog (ESC 0x0420) for SM2
sdo:
  - {index: 0x6076, sub_index: 0, type: uint32, value: 500}      # rated torque [mNm]
  - {index: 0x6072, sub_index: 0, type: uint16, value: 2000}     # max torque [per mille]
  - {index: 0x2010, sub_index: 0, type: real32, value: 0.0576}   # CSV loop gain = Pm [Nms/rad]
rpdo:
  - index: 0x1600
    channels:
      - {index: 0x6040, sub_index: 0, type: uint16, command_interface: control_word, default: 0}
      - {index: 0x6060, sub_index: 0, type: int8, command_interface: mode_of_operation, default: 10}
      - {index: 0x6071, sub_index: 0, type: int16, command_interface: effort, factor: 2000.0, default: 0}
      - {index: 0x60ff, sub_index: 0, type: int32, command_interface: velocity, factor: 1303.7972938088067, default: 0}
tpdo:
  - index: 0x1a00
    channels:
      - {index: 0x6041, sub_index: 0, type: uint16, state_interface: status_word}
      - {index: 0x6061, sub_index: 0, type: int8, state_interface: mode_of_operation_display}
      - {index: 0x6064, sub_index: 0, type: int32, state_interface: position, factor: 7.669903939428206e-4}
      - {index: 0x606c, sub_index: 0, type: int32, state_interface: velocity, factor: 7.669903939428206e-4}
      - {index: 0x6077, sub_index: 0, type: int16, state_interface: effort, factor: 5.0e-4}
      - {index: 0x603f, sub_index: 0, type: uint16, state_interface: error_code}
      - {index: 0x2200, sub_index: 0, type: int32, state_interface: spring_deflection, factor: 1.0e-5}
sm:
  - {index: 0, type: output, pdo: ~, watchdog: disable}
  - {index: 1, type: input, pdo: ~, watchdog: disable}
  - {index: 2, type: output, pdo: rpdo, watchdog: enable}
  - {index: 3, type: input, pdo: tpdo, watchdog: disable}
