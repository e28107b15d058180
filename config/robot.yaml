# LittleDog drive data per joint type: RobotConfig (lddaemon/core/robot.py).
#
# ESTIMATES. The public LittleDog sources give no motor or gear data
# (../shared/reference/littledog.md). Small hobby-class geared motors: a few
# N m at most at the joint. These values are used by both the simulator
# (motor saturation, armature, joint damping and friction) and the
# controller's model (rotor inertia added to M); change them here only.
hip_rx:
  torque_limit: 2.5     # [N m] estimate
  rotor_inertia: 1.0e-4 # [kg m^2] reflected rotor inertia, estimate
  damping: 0.01         # [N m s/rad] viscous, estimate
  friction: 0.01        # [N m] Coulomb, estimate
hip_ry:
  torque_limit: 2.5
  rotor_inertia: 1.0e-4
  damping: 0.01
  friction: 0.01
knee_ry:
  torque_limit: 2.5
  rotor_inertia: 1.0e-4
  damping: 0.01
  friction: 0.01
