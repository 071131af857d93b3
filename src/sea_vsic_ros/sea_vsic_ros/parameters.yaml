# The parameters of sea_vsic: one entry per ROS parameter name, the only place a parameter
# is declared. Read by sea_vsic_ros.param_schema; everything else is derived from it:
# the ROS descriptors each node declares (nodes.params.schema_specs), the validation and
# the flat-name -> field maps of the typed models (config.py, ControllerLimits,
# MonitorParams, PlantOptions, PlantSupervisor, BridgeParams, the simulator's couplings
# and trajectories), which node owns a name and which names a
# node reads from its peer, the output-side mapping of thesis ch. 8.1, the sections of a
# generated params file, and the tables of docs/parameters.md (a test fails when a doc
# table and this file differ: scripts/gen_param_docs.py rewrites them).
#
# Keys of an entry (only `type`, `default`, `nodes` and `description` are required):
#   type         double | int | bool | string | double_array
#   default      the value a node declares (per_node may give a node its own)
#   unit         SI unit, appended to the description as "[unit]"
#   range        [min, max], inclusive, of the ROS parameter; null = open. rclpy refuses
#                a value outside it before any node code runs. The ROS-free model may
#                take more (`check`): the analysis studies a negative Bref, a node
#                refuses one
#   choices      the values a string may take (the code's constants are derived from here)
#   read_only    true: fixed at start-up (a params file or -p); a change needs a restart
#   symbol       thesis symbol (K, J, Pt, Kref, ...); the description starts with it
#   side         motor | output: where the value is measured (the pedal's n = 38.1 gear
#                sits between them)
#   n_power      output-side value = value * n**n_power (thesis ch. 8.1: Jeq = n^2 J,
#                Pt_eq = Pt / n); config.SystemConfig.output_side applies it
#   none         the ROS value that means "no limit" (the model's inf): see below
#   check        what the model (config.py dataclasses) requires beyond the type:
#                positive (> 0) | nonnegative (>= 0); a double is always finite
#   tunable      a value changed at run time while the loop runs (the passivity guard's
#                search dimensions on the controller and the reference generator)
#   guarded      the passivity guard checks a change of it
#   nodes        the nodes that declare it (empty: a model-only field no node declares)
#   per_node     {node: {default | read_only: value}} where one node differs
#   fields       {model: attribute}: the typed field (or keyword) the flat name fills
#   description  what it does, for `ros2 param describe` and the docs
#
# "No limit": a limit of the model is inf (ControllerLimits, PlantOptions, BridgeParams).
# A ROS parameter is always finite (params files, `ros2 param set` and the nodes' set
# callback refuse inf and nan), so an entry that may be unlimited says which ROS value
# means it in `none` (only sim.torque_limit: 0), and param_schema.model_value turns it
# into inf in one place. A safety limit (limits.*, safety.*, watchdog.timeout) has no
# "none": it must be > 0, so a 0 typed by mistake is refused, never read as "unlimited".
plant.stiffness:
  type: double
  default: 252.0
  unit: Nm/rad
  range: [0.0, null]
  read_only: true
  symbol: K
  side: output
  check: positive
  nodes: [vsic_controller, reference_generator, plant_sim, ethercat_bridge]
  fields: {BridgeParams: stiffness}
  description: 'spring stiffness (> 0)'
plant.inertia:
  type: double
  default: 0.00052
  unit: kg m^2
  range: [0.0, null]
  read_only: true
  symbol: J
  side: motor
  n_power: 2
  check: positive
  nodes: [vsic_controller, reference_generator, plant_sim, ethercat_bridge]
  description: 'motor inertia, motor side (> 0)'
plant.damping:
  type: double
  default: 0.0111
  unit: Nms/rad
  range: [0.0, null]
  read_only: true
  symbol: B
  side: motor
  n_power: 2
  check: nonnegative
  nodes: [vsic_controller, reference_generator, plant_sim, ethercat_bridge]
  description: 'motor viscous damping, motor side'
plant.transmission_ratio:
  type: double
  default: 38.1
  range: [0.0, null]
  read_only: true
  symbol: n
  check: positive
  nodes: [vsic_controller, reference_generator, plant_sim, ethercat_bridge]
  fields: {BridgeParams: transmission_ratio}
  description: 'transmission ratio (1 for the numerical tables, 38.1 for the pedal; > 0)'

loop.rate_hz:
  type: double
  default: 1000.0
  unit: Hz
  range: [1.0, 1000000.0]
  read_only: true
  symbol: '1/Ts'
  check: positive
  nodes: [vsic_controller, reference_generator, plant_sim, ethercat_bridge]
  fields: {BridgeParams: rate_hz}
  description: loop rate
loop.mode:
  type: string
  default: lockstep
  choices: [lockstep, realtime]
  read_only: true
  nodes: [vsic_controller, reference_generator, plant_sim, ethercat_bridge]
  per_node: {ethercat_bridge: {default: realtime}}
  description: 'timing mode (ARCHITECTURE.md section 5; the EtherCAT bridge runs realtime only)'

torque_controller.type:
  type: string
  default: p
  choices: [p, ir, lead_lag, pi, i]
  symbol: C_t
  guarded: true
  nodes: [vsic_controller]
  description: 'C_t structure: P, IR (integral with roll-off), lead/lag, PI, I'
torque_controller.kp:
  type: double
  default: 10.0
  unit: rad/(s Nm)
  range: [0.0, null]
  symbol: Pt
  side: motor
  n_power: -1
  tunable: true
  guarded: true
  nodes: [vsic_controller]
  description: 'torque-loop proportional gain, motor side'
torque_controller.ki:
  type: double
  default: 0.0
  unit: see description
  range: [0.0, null]
  symbol: It
  side: motor
  n_power: -1
  tunable: true
  guarded: true
  nodes: [vsic_controller]
  description: 'torque-loop integral gain (pi/i: rad/(s^2 Nm); ir: gain of It wc/(s+wc), rad/(s Nm))'
torque_controller.eta:
  type: double
  default: 1.0
  range: [0.0, null]
  symbol: eta
  check: nonnegative
  tunable: true
  guarded: true
  nodes: [vsic_controller]
  description: 'lead/lag zero-to-pole ratio (eta<1 lead, eta>1 lag)'
torque_controller.cutoff:
  type: double
  default: 200.0
  unit: rad/s
  range: [0.0, null]
  symbol: wa
  check: nonnegative
  tunable: true
  guarded: true
  nodes: [vsic_controller]
  description: 'wa (lead/lag pole) or wc (IR roll-off); > 0 for lead_lag and ir'

motion_controller.type:
  type: string
  default: p
  choices: [p, pi]
  symbol: C_m
  guarded: true
  nodes: [vsic_controller]
  description: 'C_m structure: P or PI'
motion_controller.kp:
  type: double
  default: 0.0576
  unit: Nms/rad
  range: [0.0, null]
  symbol: Pm
  side: motor
  n_power: 2
  tunable: true
  guarded: true
  nodes: [vsic_controller]
  description:
    'motion-loop proportional gain, motor side; the sampled loop also needs (B+Pm)/J well
    below pi*loop.rate_hz'
motion_controller.ki:
  type: double
  default: 0.0
  unit: Nm/rad
  range: [0.0, null]
  symbol: Im
  side: motor
  n_power: 2
  tunable: true
  guarded: true
  nodes: [vsic_controller]
  description: 'motion-loop integral gain, motor side'

velocity_filter.cutoff:
  type: double
  default: 0.0
  unit: rad/s
  range: [0.0, null]
  symbol: wc
  check: nonnegative
  tunable: true
  guarded: true
  nodes: [vsic_controller]
  description: 'wc of the velocity-feedback low-pass F = wc/(s+wc); 0 = no filter'

command_mode:
  type: string
  default: torque
  choices: [torque, velocity]
  read_only: true
  nodes: [vsic_controller, plant_sim, ethercat_bridge]
  fields: {BridgeParams: command_mode}
  description:
    'what controller/command carries: torque = tau_m (the controller closes the motion loop;
    the bridge drives CST), velocity = w_ref (the drive closes the motion loop: the simulated
    drive, or the bridge in CSV)'
passivity_guard:
  type: string
  default: enforce
  choices: [enforce, warn, 'off']
  read_only: true
  guarded: true
  nodes: [vsic_controller, reference_generator]
  description:
    'enforce: reject changes that make the closed loop non-passive; warn: accept and report;
    off'
passivity_model:
  type: string
  default: sampled
  choices: [continuous, sampled]
  read_only: true
  guarded: true
  nodes: [vsic_controller, reference_generator]
  description:
    'which test the guard uses: continuous = the continuous loop''s exact test alone;
    sampled = the continuous exact test AND the sampled loop at loop.rate_hz and the
    layout''s computational delay: discrete closed loop stable and its shortage of
    passivity -min Re Z1(jw) at most passivity_dissipation'
passivity_dissipation:
  type: double
  default: 0.0
  unit: Nms/rad
  range: [0.0, null]
  read_only: true
  check: nonnegative
  guarded: true
  side: output
  nodes: [vsic_controller, reference_generator]
  description:
    'b: the least damping of whatever the pedal is coupled to (output side), declared for the
    sampled guard: a set is admitted when its sampled shortage of passivity is at most b;
    0 = strict (Re Z1 >= 0)'

limits.torque:
  type: double
  default: 100.0
  unit: Nm
  range: [1.0e-09, null]
  read_only: true
  side: output
  nodes: [vsic_controller]
  fields: {ControllerLimits: torque_limit}
  description: 'saturation of the motor torque command tau_m, output side (n * motor torque)'
limits.velocity:
  type: double
  default: 100.0
  unit: rad/s
  range: [1.0e-09, null]
  read_only: true
  side: output
  nodes: [vsic_controller]
  fields: {ControllerLimits: velocity_limit}
  description: 'saturation of the velocity reference w_ref, output side (motor velocity / n)'
limits.deflection:
  type: double
  default: 0.5
  unit: rad
  range: [1.0e-09, null]
  read_only: true
  symbol: '|th_e - th_m|'
  nodes: [vsic_controller]
  fields: {ControllerLimits: deflection_limit}
  description: >-
    spring deflection above which the controller latches a zero command and refuses to output
limits.bumpless_time_constant:
  type: double
  default: 0.05
  unit: s
  range: [0.0, 10.0]
  read_only: true
  nodes: [vsic_controller]
  fields: {ControllerLimits: bumpless_time_constant}
  description: 'decay time of the output offset that makes a gain change bumpless (0 = off)'

passivity_observer.mode:
  type: string
  default: 'off'
  choices: ['off', monitor, control]
  nodes: [vsic_controller]
  fields: {MonitorParams: mode}
  description:
    'run-time monitor: off, monitor (energy observer, oscillation detector, rendered-impedance
    estimate; flags only) or control (plus the passivity controller)'
passivity_observer.initial_energy:
  type: double
  default: 0.0
  unit: J
  range: [0.0, null]
  symbol: E0
  nodes: [vsic_controller]
  fields: {MonitorParams: initial_energy}
  description: >-
    observer energy at start and after a reset (energy the pedal may return before generation
    is flagged)
passivity_observer.max_conductance:
  type: double
  default: 1.0
  unit: rad/(s Nm)
  range: [0.0, null]
  symbol: beta_max
  nodes: [vsic_controller]
  fields: {MonitorParams: max_conductance}
  description:
    'bound of the passivity controller''s conductance beta added to the velocity reference
    (w_ref += beta tau_s while E is below its floor)'
passivity_observer.return_energy:
  type: double
  default: 0.0
  unit: J
  range: [0.0, null]
  symbol: E_ret
  nodes: [vsic_controller]
  fields: {MonitorParams: return_energy}
  description:
    'after a generation event, the energy the port may give back of what it absorbed while
    the passivity controller is armed (the floor it keeps E above follows E up, less this);
    0 = the oscillation decays to rest'
passivity_observer.hold_time:
  type: double
  default: 0.5
  unit: s
  range: [0.0, null]
  symbol: T_hold
  nodes: [vsic_controller]
  fields: {MonitorParams: hold_time}
  description:
    'the passivity controller stays armed this long after its last action (then its floor
    stays where it is)'
passivity_observer.publish_decimation:
  type: int
  default: 100
  unit: cycles
  range: [1, 1000000]
  nodes: [vsic_controller]
  description: publish controller/monitor every this many cycles

oscillation.reaction:
  type: string
  default: warn
  choices: [warn, safe_state]
  nodes: [vsic_controller]
  fields: {MonitorParams: osc_reaction}
  description:
    'on a sustained oscillation: warn (diagnostics) or safe_state (latched zero command; the
    controller refuses to output)'
oscillation.cutoff:
  type: double
  default: 60.0
  unit: rad/s
  range: [1.0e-06, null]
  nodes: [vsic_controller]
  fields: {MonitorParams: osc_cutoff}
  description: 'corner of the 2nd-order high-pass before the RMS (slower motion is the person''s)'
oscillation.window:
  type: double
  default: 0.1
  unit: s
  range: [1.0e-06, null]
  nodes: [vsic_controller]
  fields: {MonitorParams: osc_window}
  description: RMS averaging time
oscillation.sustain:
  type: double
  default: 0.2
  unit: s
  range: [0.0, null]
  nodes: [vsic_controller]
  fields: {MonitorParams: osc_sustain}
  description: 'RMS above threshold for this long = oscillation alarm'
oscillation.torque_threshold:
  type: double
  default: 0.5
  unit: Nm
  range: [1.0e-12, null]
  nodes: [vsic_controller]
  fields: {MonitorParams: osc_torque_threshold}
  description: RMS of the band-passed tau_s that counts as oscillation
oscillation.angle_threshold:
  type: double
  default: 0.005
  unit: rad
  range: [1.0e-12, null]
  nodes: [vsic_controller]
  fields: {MonitorParams: osc_angle_threshold}
  description: RMS of the band-passed th_e that counts as oscillation

fidelity.forgetting:
  type: double
  default: 0.995
  range: [0.5, 1.0]
  symbol: lambda
  nodes: [vsic_controller]
  fields: {MonitorParams: rls_forgetting}
  description: 'RLS forgetting factor of the rendered K/B/M estimate (window ~ Ts/(1 - lambda))'
fidelity.cutoff:
  type: double
  default: 100.0
  unit: rad/s
  range: [1.0e-06, null]
  nodes: [vsic_controller]
  fields: {MonitorParams: rls_cutoff}
  description: corner of the RLS regressor low-pass L(s)

executor:
  type: string
  default: events
  choices: [events, single]
  read_only: true
  nodes: [vsic_controller, reference_generator, plant_sim, ethercat_bridge]
  description:
    'rclpy executor: events = rclpy.experimental.EventsExecutor, single =
    SingleThreadedExecutor'
trust.authenticate:
  type: string
  default: enforce
  choices: ['off', enforce]
  read_only: true
  nodes: [vsic_controller, reference_generator, plant_sim, ethercat_bridge]
  description:
    'message authentication of the loop topics and of the joint guard''s requests: enforce
    (the default) = every loop message and reserve/confirm request carries a MAC (keyed
    BLAKE2b) with the session key (trust.key_file), and one without a valid MAC is counted
    and dropped; off = nothing signed or checked (stamp rules and the publisher watch only)'
trust.key_file:
  type: string
  default: ''
  read_only: true
  nodes: [vsic_controller, reference_generator, plant_sim, ethercat_bridge]
  description:
    'the session key of trust.authenticate: a file of hex digits (>= 32) that only its owner
    may read (mode 0600, owned by this user); empty = $ROS_HOME/sea_vsic/session.key
    (~/.ros/sea_vsic/session.key without ROS_HOME), created by the first node that starts
    without one; the bring-up writes one per session. Copy the file to every host of the
    suite (scp -p, mode 0600). The key itself is never a parameter: every process on the DDS
    domain can read parameters'
rt_priority:
  type: int
  default: 0
  range: [0, 99]
  read_only: true
  nodes: [vsic_controller, reference_generator, plant_sim, ethercat_bridge]
  description:
    'SCHED_FIFO priority of all the process''s threads (0 = normal scheduling; needs
    root/CAP_SYS_NICE)'
stats_file:
  type: string
  default: ''
  read_only: true
  nodes: [vsic_controller, reference_generator, plant_sim, ethercat_bridge]
  description:
    'write every cycle''s period and latency statistics (JSON) here at shutdown; empty = off
    (benchmarks)'
qos_depth:
  type: int
  default: 1000
  range: [1, 100000]
  read_only: true
  nodes: [vsic_controller, reference_generator, plant_sim, ethercat_bridge]
  description:
    'history depth of the loop topics (reliable, keep-last): how far a slow subscriber may
    fall behind before it loses samples'
input_timeout:
  type: double
  default: 0.005
  unit: s
  range: [0.0, 10.0]
  read_only: true
  nodes: [vsic_controller]
  description:
    'realtime: a tau_d older than this (relative to the state it should answer) is stale and
    the controller refuses to output (read-only: a longer timeout keeps a dead generator''s
    last tau_d on the pedal longer, and the reference''s stamp gate takes its bounds from it)'
peer_node:
  type: string
  default: reference_generator
  read_only: true
  nodes: [vsic_controller, reference_generator]
  per_node: {reference_generator: {default: vsic_controller}}
  description:
    'the peer whose parameters the passivity guard uses: the reference generator''s VE
    parameters (on the controller) or the controller''s gains (on the reference generator);
    relative names resolve in this node''s namespace'

environment.type:
  type: string
  default: spring
  choices: ['null', spring, damper, mass, voigt, mass_damper, mass_spring_damper]
  symbol: Z_d
  guarded: true
  nodes: [reference_generator]
  description: the virtual environment
environment.stiffness:
  type: double
  default: 0.0
  unit: Nm/rad
  range: [0.0, null]
  symbol: Kref
  side: output
  tunable: true
  guarded: true
  nodes: [reference_generator]
  description: virtual stiffness
environment.damping:
  type: double
  default: 0.0
  unit: Nms/rad
  range: [0.0, null]
  symbol: Bref
  side: output
  tunable: true
  guarded: true
  nodes: [reference_generator]
  description: virtual damping
environment.mass:
  type: double
  default: 0.0
  unit: kg m^2
  range: [0.0, null]
  symbol: Mref
  side: output
  tunable: true
  guarded: true
  nodes: [reference_generator]
  description: virtual mass
environment.cutoff:
  type: double
  default: 0.0
  unit: rad/s
  range: [0.0, null]
  symbol: wa
  check: nonnegative
  tunable: true
  guarded: true
  nodes: [reference_generator]
  description: 'roll-off G = wa/(s+wa) of damping and mass (0 = none where causal)'
environment.filter_stiffness:
  type: bool
  default: false
  symbol: G_k
  guarded: true
  nodes: [reference_generator]
  description: 'G_k = G: roll the stiffness off too (Thm. 5.1)'

bumpless_time_constant:
  type: double
  default: 0.05
  unit: s
  range: [0.0, 10.0]
  read_only: true
  nodes: [reference_generator]
  description: 'decay time of the tau_d offset that makes a VE change bumpless (0 = off)'
seed:
  type: int
  default: 0
  range: [0, 2147483647]
  read_only: true
  nodes: [plant_sim]
  fields: {PlantSimulator: seed}
  description: seed of the measurement-noise generator

watchdog.timeout:
  type: double
  default: 0.02
  unit: s
  range: [0.0001, 10.0]
  tunable: true
  nodes: [plant_sim, ethercat_bridge]
  per_node: {ethercat_bridge: {default: 0.05, read_only: true}}
  fields: {BridgeParams: watchdog_timeout, PlantSupervisor: watchdog_timeout}
  description:
    'no fresh command for this long, or a command stamped this long before the current sample
    -> safe state, latched until plant/enable (simulator: realtime mode)'

lockstep.timeout:
  type: double
  default: 2.0
  unit: s
  range: [0.001, 600.0]
  tunable: true
  nodes: [plant_sim]
  description: 'lockstep: no command for the current state within this time -> safe state + error'
lockstep.start_timeout:
  type: double
  default: 30.0
  unit: s
  range: [0.001, 600.0]
  read_only: true
  nodes: [plant_sim]
  description: 'lockstep: the same for the first state (peers still starting)'
lockstep.resend:
  type: double
  default: 0.1
  unit: s
  range: [0.001, 60.0]
  tunable: true
  nodes: [plant_sim]
  description: 'lockstep: re-send an unanswered state after this long'
lockstep.wait_subscribers:
  type: int
  default: 2
  range: [0, 100]
  read_only: true
  nodes: [plant_sim]
  description:
    'lockstep: start once plant/state has this many subscribers (controller + reference
    generator)'
lockstep.start_delay:
  type: double
  default: 0.0
  unit: s
  range: [0.0, 60.0]
  read_only: true
  nodes: [plant_sim]
  description:
    'lockstep: wait this long after connecting before the first state (lets recorders match
    every publisher)'
lockstep.autostart:
  type: bool
  default: true
  read_only: true
  nodes: [plant_sim]
  description:
    'lockstep: send the first state by itself once connected (after start_delay); false: wait
    for plant/start, which an observer (recorder, test probe) calls once every one of its
    subscriptions has matched, so it misses no sample'

max_steps:
  type: int
  default: 0
  range: [0, null]
  read_only: true
  nodes: [plant_sim]
  description: 'stop after this many integration steps (0 = run until stopped)'
record.path:
  type: string
  default: ''
  tunable: true
  nodes: [plant_sim]
  description:
    'composed suite (sea_suite): record its loop topics in-process into this new bag directory
    from sample 0 (empty: no recording at start-up); record/start records into it while
    running. The three-process plant_sim refuses a non-empty value (use bag_recorder)'
record.storage:
  type: string
  default: mcap
  choices: [mcap, sqlite3]
  tunable: true
  nodes: [plant_sim]
  description: 'composed suite: rosbag2 storage plugin of the in-process recording'
record.queue_size:
  type: int
  default: 2000
  range: [2, 1000000]
  read_only: true
  nodes: [plant_sim]
  description:
    'composed suite: cycle records the in-process recorder queues for its writer thread;
    full: lockstep waits, real time drops and counts the record (never blocks the cycle)'
exit_when_done:
  type: bool
  default: false
  read_only: true
  nodes: [plant_sim]
  description: exit the process after max_steps
start_enabled:
  type: bool
  default: true
  read_only: true
  nodes: [plant_sim]
  fields: {PlantSupervisor: enabled}
  description: apply commands from the start (else wait for plant/enable true)

safety.max_deflection:
  type: double
  default: 1.0
  unit: rad
  range: [1.0e-06, null]
  read_only: true
  symbol: '|th_e - th_m|'
  nodes: [plant_sim, ethercat_bridge]
  per_node: {ethercat_bridge: {default: 0.5}}
  fields: {BridgeParams: max_deflection, PlantSupervisor: max_deflection}
  description: spring deflection that latches the safe state
safety.max_torque:
  type: double
  default: 100.0
  unit: Nm
  range: [1.0e-06, null]
  read_only: true
  side: output
  nodes: [plant_sim, ethercat_bridge]
  fields: {BridgeParams: max_torque, PlantSupervisor: max_torque}
  description:
    'torque mode: |tau_m| applied is clamped to this (counted): the pedal''s rated torque,
    output side'
safety.max_torque_rate:
  type: double
  default: 50000.0
  unit: Nm/s
  range: [1.0e-06, null]
  read_only: true
  side: output
  nodes: [plant_sim, ethercat_bridge]
  fields: {BridgeParams: max_torque_rate, PlantSupervisor: max_torque_rate}
  description:
    'torque mode: a tau_m that moves faster than this from the last applied one is clamped
    (counted)'

sim.substeps:
  type: int
  default: 10
  range: [1, 10000]
  read_only: true
  nodes: [plant_sim]
  fields: {PlantOptions: substeps}
  description: integration sub-steps per control period
sim.coulomb_friction:
  type: double
  default: 0.0
  unit: Nm
  range: [0.0, null]
  read_only: true
  symbol: Fc
  side: output
  nodes: [plant_sim]
  fields: {PlantOptions: coulomb_friction}
  description: 'Coulomb friction, output side'
sim.stiction_velocity:
  type: double
  default: 1.0e-06
  unit: rad/s
  range: [1.0e-12, null]
  read_only: true
  nodes: [plant_sim]
  fields: {PlantOptions: stiction_velocity}
  description: motor speed below which it may stick
sim.torque_limit:
  type: double
  default: 0.0
  unit: Nm
  range: [0.0, null]
  read_only: true
  side: output
  none: 0.0
  nodes: [plant_sim]
  fields: {PlantOptions: torque_limit}
  description: 'actuator torque saturation, output side'
sim.end_effector_inertia:
  type: double
  default: 0.0
  unit: kg m^2
  range: [0.0, null]
  read_only: true
  symbol: Je
  nodes: [plant_sim]
  fields: {PlantOptions: end_effector_inertia}
  description: 'the pedal''s own inertia'
sim.motor_counts_per_rev:
  type: int
  default: 0
  range: [0, 1099511627776]
  read_only: true
  nodes: [plant_sim]
  fields: {PlantOptions: motor_counts_per_rev}
  description: 'motor encoder counts per motor revolution (0 = ideal)'
sim.end_effector_counts_per_rev:
  type: int
  default: 0
  range: [0, 1099511627776]
  read_only: true
  nodes: [plant_sim]
  fields: {PlantOptions: end_effector_counts_per_rev}
  description: 'pedal encoder counts per revolution (0 = ideal)'
sim.motor_noise_std:
  type: double
  default: 0.0
  unit: rad
  range: [0.0, null]
  read_only: true
  side: output
  nodes: [plant_sim]
  fields: {PlantOptions: motor_noise_std}
  description: 'motor position noise, output side'
sim.end_effector_noise_std:
  type: double
  default: 0.0
  unit: rad
  range: [0.0, null]
  read_only: true
  nodes: [plant_sim]
  fields: {PlantOptions: end_effector_noise_std}
  description: pedal position noise
sim.drive_rate_hz:
  type: double
  default: 10000.0
  unit: Hz
  range: [1.0, null]
  read_only: true
  nodes: [plant_sim]
  fields: {PlantOptions: drive_rate_hz}
  description: 'velocity mode: drive loop rate (an integer multiple of loop.rate_hz)'
sim.drive_gains:
  type: string
  default: controller
  choices: [controller, own]
  read_only: true
  nodes: [plant_sim]
  description:
    'velocity mode: drive velocity loop gains from motion_controller.* or own sim.drive_kp/ki'
sim.drive_kp:
  type: double
  default: 0.0
  unit: Nms/rad
  read_only: true
  side: motor
  nodes: [plant_sim]
  fields: {PlantOptions: drive_kp}
  description: 'drive velocity P gain, motor side (sim.drive_gains=own)'
sim.drive_ki:
  type: double
  default: 0.0
  unit: Nm/rad
  read_only: true
  side: motor
  nodes: [plant_sim]
  fields: {PlantOptions: drive_ki}
  description: 'drive velocity I gain, motor side (sim.drive_gains=own)'
sim.drive_velocity_cutoff:
  type: double
  default: 0.0
  unit: rad/s
  range: [0.0, null]
  read_only: true
  nodes: [plant_sim]
  fields: {PlantOptions: drive_velocity_cutoff}
  description: 'drive velocity filter (0 = none)'

coupling.type:
  type: string
  default: free
  choices: [free, inertia, spring, mass_spring_damper, motion_source]
  read_only: true
  nodes: [plant_sim]
  description: what is attached to the pedal
coupling.mass:
  type: double
  default: 0.0
  unit: kg m^2
  range: [0.0, null]
  read_only: true
  nodes: [plant_sim]
  fields: {Inertia: mass, MassSpringDamper: mass}
  description: attached inertia
coupling.damping:
  type: double
  default: 0.0
  unit: Nms/rad
  range: [0.0, null]
  read_only: true
  nodes: [plant_sim]
  fields: {MassSpringDamper: damping}
  description: attached damping
coupling.stiffness:
  type: double
  default: 0.0
  unit: Nm/rad
  range: [0.0, null]
  read_only: true
  nodes: [plant_sim]
  fields: {Spring: stiffness, MassSpringDamper: stiffness}
  description: attached stiffness
coupling.rest:
  type: double
  default: 0.0
  unit: rad
  read_only: true
  nodes: [plant_sim]
  fields: {Spring: rest, MassSpringDamper: rest}
  description: rest angle of the attached spring

excitation.type:
  type: string
  default: hold
  choices: [hold, sine, stepped_sine, chirp]
  read_only: true
  nodes: [plant_sim]
  description: motion source trajectory
excitation.amplitude:
  type: double
  default: 0.01
  unit: rad
  read_only: true
  nodes: [plant_sim]
  fields: {Sine: amplitude, SteppedSine: amplitude, Chirp: amplitude}
  description: amplitude
excitation.frequency:
  type: double
  default: 1.0
  unit: rad/s
  range: [0.0, null]
  read_only: true
  nodes: [plant_sim]
  fields: {Sine: frequency}
  description: sine frequency w
excitation.phase:
  type: double
  default: 0.0
  unit: rad
  read_only: true
  nodes: [plant_sim]
  fields: {Sine: phase}
  description: sine phase
excitation.offset:
  type: double
  default: 0.0
  unit: rad
  read_only: true
  nodes: [plant_sim]
  fields: {Sine: offset}
  description: sine offset
excitation.ramp_time:
  type: double
  default: 0.0
  unit: s
  range: [0.0, null]
  read_only: true
  nodes: [plant_sim]
  fields: {Sine: ramp_time, Chirp: ramp_time}
  description: 'raised-cosine ramp-in (and out, chirp)'
excitation.frequencies:
  type: double_array
  default: [1.0, 3.0, 10.0]
  unit: rad/s
  read_only: true
  nodes: [plant_sim]
  fields: {SteppedSine: frequencies}
  description: stepped sine frequencies
excitation.cycles:
  type: double
  default: 5.0
  range: [0.0, null]
  read_only: true
  nodes: [plant_sim]
  fields: {SteppedSine: cycles}
  description: 'stepped sine: periods per frequency'
excitation.ramp_cycles:
  type: double
  default: 1.0
  range: [0.0, null]
  read_only: true
  nodes: [plant_sim]
  fields: {SteppedSine: ramp_cycles}
  description: 'stepped sine: ramp-in periods per frequency'
excitation.omega_start:
  type: double
  default: 0.5
  unit: rad/s
  range: [1.0e-09, null]
  read_only: true
  nodes: [plant_sim]
  fields: {Chirp: omega_start}
  description: chirp start frequency
excitation.omega_end:
  type: double
  default: 30.0
  unit: rad/s
  range: [1.0e-09, null]
  read_only: true
  nodes: [plant_sim]
  fields: {Chirp: omega_end}
  description: chirp end frequency
excitation.duration:
  type: double
  default: 20.0
  unit: s
  range: [1.0e-09, null]
  read_only: true
  nodes: [plant_sim]
  fields: {Chirp: duration}
  description: chirp duration
excitation.method:
  type: string
  default: logarithmic
  choices: [linear, logarithmic]
  read_only: true
  nodes: [plant_sim]
  fields: {Chirp: method}
  description: chirp sweep law
excitation.angle:
  type: double
  default: 0.0
  unit: rad
  read_only: true
  nodes: [plant_sim]
  fields: {Hold: angle}
  description: hold angle

impact.torque:
  type: double
  default: 1.0
  unit: Nm
  tunable: true
  nodes: [plant_sim]
  description: 'plant/impact: external torque on the pedal'
impact.duration:
  type: double
  default: 0.01
  unit: s
  range: [1.0e-06, null]
  tunable: true
  nodes: [plant_sim]
  description: 'plant/impact: duration of that torque'

ethercat.interface:
  type: string
  default: ''
  read_only: true
  nodes: [ethercat_bridge]
  description: 'network interface of the EtherCAT segment (required; ''ip link'' lists them)'
ethercat.allow_addressed_interface:
  type: bool
  default: false
  read_only: true
  nodes: [ethercat_bridge]
  description:
    'use an interface with a global IP address or the default route anyway (refused otherwise:
    that is a LAN port, not an EtherCAT segment)'
ethercat.slave_config:
  type: string
  default: config/ethercat/sea_pedal_drive.yaml
  read_only: true
  nodes: [ethercat_bridge]
  description:
    'slave config YAML (ICube ethercat_driver_ros2 conventions) (a relative path is tried from
    the working directory, then the workspace root)'
ethercat.slave_position:
  type: int
  default: 0
  range: [0, 65535]
  read_only: true
  nodes: [ethercat_bridge]
  fields: {BridgeParams: slave_position}
  description: position of the drive on the bus
ethercat.wkc_miss_limit:
  type: int
  default: 3
  range: [1, 1000]
  read_only: true
  nodes: [ethercat_bridge]
  fields: {BridgeParams: wkc_miss_limit}
  description: 'consecutive working-counter misses -> safe state and recovery'
ethercat.al_check_period:
  type: double
  default: 0.1
  unit: s
  range: [0.001, 10.0]
  read_only: true
  nodes: [ethercat_bridge]
  fields: {BridgeParams: al_check_period_s}
  description: AL status probe period
ethercat.enable_timeout:
  type: double
  default: 0.5
  unit: s
  range: [0.001, 10.0]
  read_only: true
  nodes: [ethercat_bridge]
  fields: {BridgeParams: enable_timeout_s}
  description: 'enable request -> OPERATION ENABLED within this, else safe state'
ethercat.enable_ramp:
  type: double
  default: 0.2
  unit: s
  range: [0.0, 10.0]
  read_only: true
  nodes: [ethercat_bridge]
  fields: {BridgeParams: enable_ramp_s}
  description:
    'after enable the command limit ramps from 0 to safety.max_torque (or safety.max_velocity)
    over this time (no jolt at the pedal); 0 = off'
ethercat.recovery_min_interval:
  type: double
  default: 0.5
  unit: s
  range: [0.0, 60.0]
  read_only: true
  nodes: [ethercat_bridge]
  fields: {BridgeParams: recovery_min_interval_s}
  description: minimum time between two recovery attempts
ethercat.recovery_max_attempts:
  type: int
  default: 6
  range: [1, 1000]
  read_only: true
  nodes: [ethercat_bridge]
  fields: {BridgeParams: recovery_max_attempts}
  description: recovery attempts before giving up (until the next enable request)
ethercat.rt_priority:
  type: int
  default: 0
  range: [0, 99]
  read_only: true
  nodes: [ethercat_bridge]
  description:
    'SCHED_FIFO priority of the cycle thread (0 = normal scheduling; needs root or
    CAP_SYS_NICE; on a loaded machine 1 kHz needs it)'
ethercat.reconfigure_attempts:
  type: int
  default: 2
  range: [0, 1000]
  read_only: true
  nodes: [ethercat_bridge]
  fields: {BridgeParams: reconfigure_attempts}
  description: attempts at reconfiguration before escalating to full re-initialisation
ethercat.bring_up_attempts:
  type: int
  default: 3
  range: [1, 100]
  read_only: true
  nodes: [ethercat_bridge]
  fields: {BridgeParams: bring_up_attempts}
  description: >-
    start-up attempts on a bus error or a mapped size that differs from the slave config (a
    wrong slave identity is not retried)

limits.check_stability:
  type: bool
  default: true
  read_only: true
  nodes: []
  fields: {ControllerLimits: check_stability}
  description:
    'model only (no node declares it): reject a configuration whose sampled loop is unstable
    (clamped pedal; velocity mode: ideal drive)'

safety.max_velocity:
  type: double
  default: 100.0
  unit: rad/s
  range: [1.0e-06, null]
  read_only: true
  side: output
  nodes: [plant_sim, ethercat_bridge]
  fields: {BridgeParams: max_velocity, PlantSupervisor: max_velocity}
  description: 'velocity mode: |w_ref| applied is clamped to this (counted), output side'

output:
  type: string
  default: bag
  read_only: true
  nodes: [bag_recorder]
  description: bag directory to create (the --output flag wins)
storage:
  type: string
  default: mcap
  choices: [mcap, sqlite3]
  read_only: true
  nodes: [bag_recorder]
  description: rosbag2 storage plugin (the --storage flag wins)
namespace:
  type: string
  default: /sea
  read_only: true
  nodes: [bag_recorder]
  description: the suite's namespace; relative topic names are under it (the --namespace flag wins)
duration:
  type: double
  default: 0.0
  unit: s
  range: [0.0, null]
  read_only: true
  nodes: [bag_recorder]
  description: stop after this long; 0 = until SIGINT/SIGTERM (the --duration flag wins)
depth:
  type: int
  default: 1000
  range: [1, 100000]
  read_only: true
  nodes: [bag_recorder]
  description: history depth of each recording subscription (keep-last)
