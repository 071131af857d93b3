# Variant of sea_pedal_drive.yaml for a pedal whose second encoder reads the
# end-effector angle (CiA 402 additional position actual value 0x60E4:1, 2^17 counts/rev)
# instead of the spring deflection, mapped through the second PDO pair 0x1601/0x1A01
# (shows PDO remapping). Torque-only command set; the bridge must run command_mode torque.
vendor_id: 0x00000de5
product_id: 0x5ea40201
auto_fault_reset: true
sm_watchdog_ms: 50.0
sdo:
  - {index: 0x6076, sub_index: 0, type: uint32, value: 500}
  - {index: 0x6072, sub_index: 0, type: uint16, value: 2000}
rpdo:
  - index: 0x1601
    channels:
      - {index: 0x6040, sub_index: 0, type: uint16, command_interface: control_word}
      - {index: 0x6071, sub_index: 0, type: int16, command_interface: effort, factor: 2000.0}
      - {index: 0x6060, sub_index: 0, type: int8, command_interface: mode_of_operation, default: 10}
tpdo:
  - index: 0x1a01
    channels:
      - {index: 0x6041, sub_index: 0, type: uint16, state_interface: status_word}
      - {index: 0x6064, sub_index: 0, type: int32, state_interface: position, factor: 7.669903939428206e-4}
      - {index: 0x606c, sub_index: 0, type: int32, state_interface: velocity, factor: 7.669903939428206e-4}
      - {index: 0x60e4, sub_index: 1, type: int32, state_interface: end_effector_position, factor: 4.7936899621426287e-5}
sm:
  - {index: 0, type: output, pdo: ~, watchdog: disable}
  - {index: 1, type: input, pdo: ~, watchdog: disable}
  - {index: 2, type: output, pdo: rpdo, watchdog: enable}
  - {index: 3, type: input, pdo: tpdo, watchdog: disable}
