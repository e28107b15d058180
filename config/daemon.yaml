# lddaemon: DaemonConfig (lddaemon/daemon/config.py).
# Host control period [s]: 100 Hz, LittleDog's host rate. The simulated robot holds its own
# copy (config/sim.yaml host_period); tests/test_shared_parameters.py checks they agree.
period_s: 0.01
# Real time: the loop follows the robot's states (lddaemon/daemon/rate.py PhaseLock); null:
# a grid of its own phase, which acts on each state 0-10 ms after it came. The simulator's
# states arrive 6-14 ms apart (p1-p99): a deadline late_ms after their mean arrival, and
# a tick that starts as soon as its state is in, up to window_ms before the deadline.
state_lock:
  late_ms: 3.0
  window_ms: 6.0
controller: "LG-F/ID"          # one of the twelve: {HG,MG,LG}-{PD,F,F/ID,ID}
# Stand-up and sit-down run with this controller, whatever the walking one is:
# with LG gains and no feedforward the robot could not lift its own weight.
standup_controller: "HG-ID"

safety:
  state_timeout_ms: 30.0       # robot state older than this -> SAFE (3 ticks)
  mocap_timeout_ms: 100.0      # trunk pose older than this while standing/walking -> SAFE
  hold_kp: 4.0                 # [N m/rad] damped posture hold of SAFE and of the exit command
  hold_kd: 0.05                # [N m s/rad]
  limp_after_s: 3.0            # SAFE after a fall / e-stop -> LIMP after this long
  resume_within_s: 0.5         # stale state recovered within this -> carry on (stalls of 40-120 ms)

# The link's quality (lddaemon/daemon/link.py; LinkConfig), running means in robot time:
# state loss (gaps in the state's seq), command loss (the robot's skipped_cycles: periods
# without a command) and the round trip (state sample -> the command it asked for applied).
# DEGRADED: the walk stops at its next stop point and stands; LOST: the robot sits down.
# Measured in lockstep on flat ground (docs/faults.md, "Loss and latency"): 20 % loss walks
# on, 60 % command or state loss fell in 6 of 12 walks before this existed. Over 0.75 s the
# running mean of 20 % loss strays by 0.032 (one sigma; its largest in 2000 s of the link
# model of tests/daemon/test_link.py, seed 5: 0.34; over 0.5 s it reached 0.35 in one of six
# 20 s lockstep walks, and a 0.35 threshold stopped that walk for 1.4 s); that of
# 60 % loss reaches 0.4 after 0.75 s ln 3 = 0.8 s on average, 0.5 after 1.3 s.
link:
  window_s: 0.75               # [s] time constant of the running means (robot time)
  degraded_loss: 0.4           # [1] state or command loss above this -> LINK_DEGRADED
  lost_loss: 0.5               # [1] above this -> LINK_LOST (sit down)
  clear_loss: 0.25             # [1] both below this (and frozen and the round trip below theirs) ...
  # [1] part of the time the robot is FROZEN (its watchdog): commands that come in bursts or
  # late freeze a walking robot although few are lost (real time, a relay starved under load:
  # 9 freezes in 8 s, 5 of them within 1.2 s, then a fall, campaign row 3d); 20 % command
  # loss freezes it 1-3 times in 8 s (2e), each for 3-5 periods.
  degraded_frozen: 0.15
  clear_frozen: 0.05
  recover_s: 1.0               # [s] ... for this long: good again (the walk goes on)
  degraded_rtt_ms: 100.0       # [ms] round trip above this -> LINK_DEGRADED (20 ms each way: ~50)
  clear_rtt_ms: 80.0           # [ms]

# Fall detection (lddaemon/estimation/falls.py; FallConfig). A criterion that fires latches
# FALL: SAFE, then LIMP after safety.limp_after_s; one log line names it and its value.
# Only what the real robot reports is used (VICON pose, joint encoders, foot force
# sensors, IMU), never the simulator's truth. Tilt is checked in every mode, the other
# criteria only in BALANCING, WALKING and STOPPING (standing up starts sitting or lying).
# Margins measured in the walks are in docs/results.md, "Falls".
fall:
  # |roll| or |pitch| beyond this -> FALL, immediately; relative to the planned trunk while a
  # walk's plan is in force (it tilts the trunk with the terrain, up to planner.yaml
  # max_trunk_tilt_deg: a barrier's 25 deg nose-up tripped an absolute 35 deg limit on
  # a robot that stood), else against level. The course's unperceived 2-4 cm blocks rock
  # the trunk to 27 deg and it recovers (measured, LG-F/ID seed 0), so a tighter limit
  # would stop good walks; the falls that do not tilt this far are left to the criteria below.
  tilt_deg: 35.0
  # [m] trunk origin above the ground under it. Standing: ~0.13 (planner trunk_height
  # 0.12 above the foot centres + the foot radius; the least seen walking flat, course,
  # box_3cm, rocks, slope: 0.111). Belly on the ground: 0.03-0.035 (the trunk box's half
  # height). 0.06: half the standing height, 5 cm below the least seen walking.
  trunk_min_height_m: 0.06
  # [m] lowest trunk-box corner or knee (joint less the shank radius) above the ground.
  # Walking, the least seen is 0.045 (a knee, course); lying on the belly 0.000-0.012
  # (the pose and the map are a few mm off). 0.02: between the two.
  body_clearance_m: 0.02
  # [s] trunk_low and body_contact must hold this long: longer than the trunk's dip
  # when a foot lands on an unperceived block (tens of ms), short of a crawl step.
  contact_debounce_s: 0.2
  # [1] part of m g not carried by the feet (IMU vertical specific force x mass minus
  # the feet's vertical forces). Crawling: three feet carry all of it (about 0); a shank
  # resting on the edge of an unperceived block carries up to 0.35 of it for 0.2 s, 0.24
  # for 0.5 s (measured on box_3cm and course); high-centred or on the knees: most of it.
  unsupported_fraction: 0.6
  # [s] the weight criterion's debounce: longer, as a shank on an edge is no fall.
  unsupported_debounce_s: 0.5

behaviour:
  auto_stand: true             # stand up as soon as the robot and its pose are seen
  auto_walk: false             # walk the course without waiting for `lddaemon ctl start`
  sit_after_walk: false        # sit down and go limp at the end of the course
  balance_s: 1.0               # [s] balancing before an automatic walk
  walk_distance_m: 2.0         # the automatic walk (and START without a goal): a goal this far straight ahead [m]
  speed_mps: 0.08              # desired mean speed (the planner's v-bar_x; its one source) [m/s]
  goal_tolerance_m: 0.03       # a walk ending this close to its goal position has reached it [m]
  goal_tolerance_deg: 5.0      # ... and this close to its yaw [deg]
  standup_s: 2.0               # [s] duration of the stand-up move
  sit_s: 1.5                   # [s] duration of the sit-down move
  sit_height_m: 0.08           # trunk origin above the feet when sitting [m]

estimator:
  mocap_period: 0.01           # [s] nominal VICON frame period (100 Hz)
  velocity_time_constant: 0.03 # [s] low-pass of the VICON velocity / IMU fusion
  gyro_time_constant: 0.005    # [s] low-pass of the gyro
  joint_rate_time_constant: 0.0  # [s] 0: joint rates used as measured
  orientation_gain: 0.2        # fraction of the IMU-VICON attitude error corrected per frame
  contact_force: 1.5           # [N] normal foot force above which a foot is in contact
  mocap_max_jump: 0.05         # [m] a VICON trunk position this far from the last one is an outlier
  mocap_max_turn: 0.35         # [rad] so is an orientation this far (20 deg) from the estimate
  mocap_relock_frames: 10      # outliers in a row after which VICON is believed again

realtime:
  enabled: false               # true: apply the options below at start-up (needs privileges)
  sched_fifo_priority: 10
  cpu_affinity: []
  lock_memory: true
