# Controller selection and gains: ControllerConfig (lddaemon/control/controllers.py).
#
# Default controller, "<gains>-<law>": gains HG | MG (= HG/2) | LG (= HG/6),
# law PD | F (PD + force control) | F/ID (PD + force + inverse dynamics
# feedforward) | ID (PD + inverse dynamics feedforward). Paper, section V.A.
controller: LG-F/ID

# HG gain set, the same for every leg. INITIAL ESTIMATES, to be tuned in
# simulation (the paper does not publish its gains). MG and LG are derived by
# scaling both kp and kd.
#
# Stability of the robot's 400 Hz servo (dt = 2.5 ms): the derivative term
# acts like explicit Euler on the joint's own inertia I (link + rotor), so
# kd * dt / I must stay well below 2; we keep it <= 1 over the whole joint
# range. Smallest I (URDF link inertia + 1.0e-4 rotor, config/robot.yaml):
# knee_ry 1.5e-4 (any posture), hip_rx 2.2e-4 (leg folded), hip_ry 4.0e-4
# kg m^2. kd = 0.12 everywhere would give 1.95 at the knee and 1.36 at hip_rx,
# so those get 0.06 (0.97) and 0.08 (0.91); hip_ry keeps 0.12 (0.75). Damping
# ratio at the walking posture with kp = 12: ~0.4 (hip_rx), ~0.7 (hip_ry, knee).
# tests/control/test_controllers.py checks the margin against the model.
high_gains:
  hip_rx:
    kp: 12.0    # [N m/rad]
    kd: 0.08    # [N m s/rad]
  hip_ry:
    kp: 12.0    # [N m/rad]
    kd: 0.12    # [N m s/rad]
  knee_ry:
    kp: 12.0    # [N m/rad]
    kd: 0.06    # [N m s/rad]

# k_F [dimensionless], in [0, 5]: the scalar force gain of eq. 9; the daemon sends the
# matrices force_gain[leg] = k_F J^T R_WL (robot_command_t). Tuned in sim:
# the on-board loop F_{k+1} = F_0 - k_F (F_k - lambda) is stable for k_F < 1,
# but with k_F = 0.5 (and 0.2) LG-F/ID drifted sideways and slipped back
# (0.03 m/s over flat ground); 0.1 walks at 0.075 m/s, like LG-ID.
# `lddaemon ctl set k_F VALUE` changes it at run time, within the same bound.
k_F: 0.1

# The friction the controller counts on (rubber feet on boards; the simulator has 1.0):
# eq. 7's predicted forces needing more at a stance foot raise the FRICTION flag.
friction_coefficient: 0.6

# The stance's internal forces (feet pushed against each other, the trunk's net wrench
# unchanged): least_norm, those of eq. 4's least-norm torque as eq. 7 gives them (the
# paper; each foot's force leans ~21 deg toward the trunk's centre on flat ground,
# docs/planning.md item 7); least_tangential, where those need more friction than
# friction_coefficient at a foot, moved toward the least tangential force about the
# perceived ground's normals as far as needed, the torque with them
# (lddaemon/control/force_distribution.py). Why: on the 15 deg ramp of slope_15 eq. 7 asked
# the hind feet for |f_t|/f_n 0.55 on average and beyond 1 in three-leg support, the
# low-gain stance legs slid downhill (31 mm per stance) and LG-F/ID fell on 5 of 5 seeds
# (10 of 10 cross with this; docs/planning.md, "The 15 deg ramp").
force_distribution: least_tangential
