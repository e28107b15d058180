# Simulated LittleDog (sim_robot): SimConfig in sim_robot/sim_config.py.
# Values marked "estimate" are not published for LittleDog; they are chosen to
# be plausible for the hardware (littledog.md) and live only here.
servo_rate_hz: 400.0        # on-board servo rate (paper, III.A)
host_period: 0.01           # 100 Hz host cycle: one robot_state_t per period (= daemon.yaml period_s, tested)
watchdog_timeout: 0.05      # [s] no fresh command -> FROZEN (issue 4 default)
motion_limit_margin: 0.01   # [rad] AT_MOTION_LIMIT when within this of a limit
lockstep_resend: 0.5        # [s wall] lockstep: resend the state if no command arrived
truth_rate_hz: 100.0        # SIM_TRUTH
heightmap_period: 1.0       # [s] perceived terrain republished (and once at start)
cpu_temperature: 45.0       # [deg C] constant

physics:
  # timestep = 1 / (400 Hz * substeps) = 0.833 ms: at most 1 ms, a whole number
  # of steps per 2.5 ms servo tick (the torque is held exactly over the tick, as
  # the zero-order-hold servo does), 6 steps per contact time constant (MuJoCo
  # needs >= 2), and fast enough for the 40x real-time target (~14 us a step).
  substeps: 3
  cone: elliptic            # the usual choice for legged contact: no pyramid artefacts
  impratio: 10.0            # stiff friction relative to normal: stance feet do not creep
  friction: [1.0, 0.005, 0.0001]  # sliding (rubber foot on board), torsional [m], rolling [m]
  foot_condim: 3            # point feet: sliding friction only
  # Stiffer than MuJoCo's default (0.02 s, 0.9/0.95): with the default the light
  # feet sink 18 mm into the floor; this gives ~0.6 mm. Set on every geom so
  # MuJoCo's mixing of the two geoms' parameters changes nothing.
  solref: [0.005, 1.0]
  solimp: [0.95, 0.99, 0.001]
  iterations: 50
  ls_iterations: 20
  tolerance: 1.0e-8

link:                       # wireless link, estimate
  to_robot: {latency: 0.002, jitter: 0.001, loss: 0.0}
  to_host: {latency: 0.002, jitter: 0.001, loss: 0.0}

frozen:                     # watchdog hold (docs/sim_robot.md)
  k: 3.0                    # [N m/rad]
  b: 0.05                   # [N m s/rad]

sensors:
  joints:
    resolution: 0.0005      # [rad] encoder quantum, estimate (~12.6k counts/rev at the joint)
    q_noise: 0.0            # [rad]
    qd_noise: 0.01          # [rad/s]
  imu:
    quat_noise: 0.002       # [rad]
    gyro_noise: 0.005       # [rad/s]
    gyro_bias: 0.002        # [rad/s]
    acc_noise: 0.05         # [m/s^2]
    acc_bias: 0.05          # [m/s^2]
    # Ranges (not in the LittleDog sheet; a MEMS IMU's): readings saturate there, inside the
    # host's plausibility bounds (lddaemon/core/protocol.py), which drop a whole state.
    gyro_range: 34.9        # [rad/s] per axis, 2000 deg/s
    acc_range: 156.9        # [m/s^2] per axis, 16 g
  foot_force:
    noise: 0.1              # [N]
    bias: 0.1               # [N]
    # [N] per component, where the load cell saturates (our choice, 5.5x the robot's weight):
    # an impact on MuJoCo's stiff contact reached 205 N for a period in the real-time course
    # demo, and the daemon dropped that state (protocol.FOOT_FORCE_MAX = 200 N).
    range: 150.0

vicon:
  rate_hz: 100.0            # 120.0 also supported
  latency: 0.005            # [s] capture -> host
  pos_noise: 0.0002         # [m]
  rot_noise: 0.002          # [rad]
  dropout: 0.0

battery:                    # estimate: 2-cell lithium polymer pack
  v_full: 8.2
  v_min: 6.6
  drain_rate: 0.0005        # [V/s]: ~ 50 min from full to empty at idle
  r_internal: 0.1           # [ohm]
  idle_current: 0.5         # [A]
  current_per_nm2: 0.4      # [A/(N m)^2]

# Where the robot is set down at reset (feet on the terrain, LIMP), FL leg, others mirrored.
# Not the daemon's stance (config/planner.yaml): its stand-up moves from what it measures.
initial:
  hip_rx: 0.0
  hip_ry: 0.6
  knee_ry: -1.2

# External pushes on the trunk (PushConfig): none in normal runs; for push tests and
# tools/push_sweep.py, e.g. --set 'pushes=[{trigger: time, at: 2.3, impulse_W: [0.0, 1.0, 0.0], duration: 0.1}]'
# trigger: time (at [s] simulated) or distance (at [m]: the trunk this far from where it was
# set down, truth); impulse_W [N s] in W, delivered as a constant force over duration [s]
# (a whole number of 2.5 ms servo periods), at the trunk's centre of mass.
pushes: []
