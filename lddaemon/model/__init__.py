"""Kinematics and dynamics of LittleDog (pure numpy + Pinocchio, no I/O).

* :mod:`lddaemon.model.leg_ik`: analytic 3-DOF leg kinematics in the trunk frame.
* :mod:`lddaemon.model.rigid_body`: the floating-base Pinocchio model, per tick.
"""
