"""SimRobot: the simulated LittleDog, one servo tick at a time.

:class:`SimRobot` is the one adapter that reads MuJoCo arrays (``qpos``,
``qvel``, ``qacc``, ``xpos``, ``xquat``/``xmat``, ``cfrc_ext``, contacts);
everything else (servo, sensors, link, protocol) sees numpy arrays in API
order with the frames named below.

Frames: W world, B trunk (= IMU frame), L lower-leg link of a leg (= foot
force sensor frame; the foot body has the same axes), U upper-leg link.

Timing of one tick (robot time t -> t + 2.5 ms): the servo computes the
torque from the sensor sample taken at t; the torque is held (zero-order
hold) over ``substeps`` physics steps; then the sensors sample the new state
at t + 2.5 ms. Foot forces come from the contact solution of the last
physics step (at most one physics step, 0.833 ms, old). A configured push
(config/sim.yaml ``pushes``, :mod:`sim_robot.pushes`) is written into the
trunk's ``xfrc_applied`` (force at its centre of mass, W) for the tick's steps.

Speed (the per-tick Python work is a large part of a tick, ~14 us of physics
per step): views onto the MuJoCo arrays the loop reads and writes are made
once; the measured sample lives in one vector ``[q | qd | f | 1]`` that the
servo law multiplies by one matrix (servo.CompiledCommand); ``cfrc_ext``
(mj_rnePostConstraint) is computed at most once per tick and only when
foot forces or contact truth are asked for.
"""

from __future__ import annotations

import mujoco
import numpy as np

from lddaemon.core.robot import (
    API_JOINT_NAMES,
    FOOT_NAMES,
    FOOT_RADIUS,
    FORE,
    NUM_JOINTS,
    NUM_LEGS,
    Q_MAX,
    Q_MIN,
    SIDE,
    JointOrdering,
    RobotConfig,
    quat_wxyz_to_xyzw,
)

from .pushes import PushSchedule
from .scenarios import Scenario
from .sensors import Battery, FootForceSensors, Imu, JointEncoders, Vicon
from .servo import X_F, X_Q, X_QD, Servo, ServoCommand, new_sample
from .sim_config import PushConfig, SimConfig
from .world import (
    GROUP_PERCEIVED,
    GROUP_UNPERCEIVED,
    ROOT_JOINT,
    TRUNK_BODY,
    TRUNK_GEOM,
    build_world,
    foot_geom_name,
    lower_leg_name,
    shank_geom_name,
    upper_leg_name,
)

# A shank contact this close to the knee joint [m] counts as "the knee touched
# the ground" (fallen); contacts lower on the shank happen when stepping on an
# edge and are not a fall.
KNEE_CONTACT_RADIUS = 0.03
# Clearance [m] between the feet and the terrain when the robot is placed.
PLACE_CLEARANCE = 0.0005
RAY_TOP = 5.0  # [m] height rays start from


def _index_slice(idx: np.ndarray) -> slice | None:
    """A slice selecting the same rows as ``idx`` (evenly spaced, increasing), else None."""
    i0, n = int(idx[0]), len(idx)
    step = int(idx[1] - idx[0]) if n > 1 else 1
    if step > 0 and np.array_equal(idx, i0 + step * np.arange(n)):
        return slice(i0, i0 + step * (n - 1) + 1, step)
    return None


def _contiguous_view(a: np.ndarray, idx: np.ndarray) -> np.ndarray | None:
    """``a[idx]`` as a view if ``idx`` is a run of consecutive indices, else None."""
    sl = _index_slice(idx)
    return a[sl] if sl is not None and sl.step == 1 else None


def nominal_posture(hip_rx: float, hip_ry: float, knee_ry: float) -> np.ndarray:
    """API-order joint angles (12,) from the FL leg's angles, mirrored:
    hind legs negate hip_ry and knee_ry, right legs negate hip_rx."""
    q = np.empty(NUM_JOINTS)
    for leg in range(NUM_LEGS):
        q[3 * leg : 3 * leg + 3] = (SIDE[leg] * hip_rx, FORE[leg] * hip_ry, FORE[leg] * knee_ry)
    return q


class SimRobot:
    """The robot's physics, on-board servo and sensors (no transport, no clock).

    ``t`` [s] is the robot clock: ``tick * servo_period`` exactly (integer
    ticks, so lockstep runs are bit-reproducible).
    """

    def __init__(self, cfg: SimConfig, robot_cfg: RobotConfig, scenario: Scenario, seed: int = 0):
        self.cfg, self.robot_cfg, self.scenario, self.seed = cfg, robot_cfg, scenario, seed
        self.spec = build_world(scenario, robot_cfg, cfg.physics, cfg.timestep)
        self.model = self.spec.compile()
        self.data = mujoco.MjData(self.model)
        m = self.model
        names = [m.joint(j).name for j in range(m.njnt) if m.joint(j).name != ROOT_JOINT]
        self.ordering = JointOrdering.from_engine_names(names)
        self.qpos_adr = np.array([m.jnt_qposadr[m.joint(n).id] for n in API_JOINT_NAMES])
        self.dof_adr = np.array([m.jnt_dofadr[m.joint(n).id] for n in API_JOINT_NAMES])
        self.act_id = np.array([m.actuator(n).id for n in API_JOINT_NAMES])
        self.trunk_id = m.body(TRUNK_BODY).id
        self.foot_body = np.array([m.body(n).id for n in FOOT_NAMES])
        self.lower_body = np.array([m.body(lower_leg_name(leg)).id for leg in range(NUM_LEGS)])
        self.upper_body = np.array([m.body(upper_leg_name(leg)).id for leg in range(NUM_LEGS)])
        self.foot_geom = np.array([m.geom(foot_geom_name(leg)).id for leg in range(NUM_LEGS)])
        self.shank_geom = np.array([m.geom(shank_geom_name(leg)).id for leg in range(NUM_LEGS)])
        self.trunk_geom = m.geom(TRUNK_GEOM).id
        self.tracked_body = np.concatenate([[self.trunk_id], self.upper_body, self.lower_body])
        # flat indices into xquat (nbody, 4) (w, x, y, z) giving the tracked bodies' (x, y, z, w)
        self._tracked_xyzw = (self.tracked_body[:, None] * 4 + [1, 2, 3, 0]).ravel()
        self._foot_leg = {int(g): leg for leg, g in enumerate(self.foot_geom)}
        self._shank_leg = {int(g): leg for leg, g in enumerate(self.shank_geom)}
        self._qpos_api_idx = np.concatenate([np.arange(7), self.qpos_adr])
        self._qvel_api_idx = np.concatenate([np.arange(6), self.dof_adr])
        self.substeps = cfg.physics.substeps
        self._servo_period = cfg.servo_period
        self.g_W = np.array(m.opt.gravity)
        self._g_W = self.g_W.tolist()
        # the servo writes its torque straight into MuJoCo's controls when they are in
        # API order (a view; MuJoCo's buffers never move), else step_tick copies it
        self._ctrl = _contiguous_view(self.data.ctrl, self.act_id)
        self.servo = Servo(
            robot_cfg.per_joint("torque_limit"),
            Q_MIN,
            Q_MAX,
            cfg.watchdog_timeout,
            cfg.frozen.k,
            cfg.frozen.b,
            cfg.motion_limit_margin,
            tau_out=self._ctrl,
        )
        # measured sensor sample of the current time: views into the servo's
        # sample vector x = [q | qd | f | 1] (reused every tick)
        self._x = new_sample()
        self.q_meas = self._x[X_Q]
        self.qd_meas = self._x[X_QD]
        self.foot_force_meas = self._x[X_F].reshape(NUM_LEGS, 3)
        self._f_L = np.zeros((NUM_LEGS, 3))
        self._ray_geom = np.zeros(1, np.int32)
        self._ray_pnt = np.zeros(3)
        self._ray_down = np.array([0.0, 0.0, -1.0])
        self._ray_groups = {}
        for perceived_only in (False, True):
            groups = np.zeros(6, np.uint8)
            groups[GROUP_PERCEIVED] = 1
            groups[GROUP_UNPERCEIVED] = 0 if perceived_only else 1
            self._ray_groups[perceived_only] = groups
        # views onto MuJoCo's arrays (its buffers never move): API-order joints
        # when the engine's order is contiguous, else index arrays
        d = self.data
        self._qpos_j = _contiguous_view(d.qpos, self.qpos_adr)
        self._qvel_j = _contiguous_view(d.qvel, self.dof_adr)
        self._R_WB = d.xmat[self.trunk_id]  # (9,) row-major R_WB
        # foot force: f_W (4, 3) and R_WL (4, 3, 3), views when the foot bodies' ids are
        # evenly spaced (they are: one leg's bodies after another's)
        feet = _index_slice(self.foot_body)
        self._foot_f_W = None if feet is None else d.cfrc_ext[feet, 3:6]
        self._foot_R_WL = None if feet is None else d.xmat[feet].reshape(NUM_LEGS, 3, 3)
        self._w_WB_B = d.qvel[3:6]  # free joint: angular velocity in B
        self._a_WB_W = d.qacc[0:3]  # free joint: linear acceleration in W
        self._rne_tick = -1  # tick at which cfrc_ext was last computed
        # the pushes' force on the trunk at its centre of mass, world axes (config/sim.yaml, SIM_PUSH)
        self._push_f_W = d.xfrc_applied[self.trunk_id, 0:3]
        self.reset()

    # --- set-up ---------------------------------------------------------------
    def _seed_sensors(self) -> None:
        streams = np.random.SeedSequence(self.seed).spawn(5)
        rng = [np.random.default_rng(s) for s in streams]
        s = self.cfg.sensors
        self.encoders = JointEncoders(s.joints, rng[0])
        self.foot_sensors = FootForceSensors(s.foot_force, rng[1])
        self.imu = Imu(s.imu, rng[2])
        self.vicon = Vicon(self.cfg.vicon, rng[3])
        self.battery = Battery(self.cfg.battery)

    def terrain_height(self, x: float, y: float, perceived_only: bool = False) -> float:
        """Terrain height z [m] in W below (x, y) by a vertical ray (nan if none)."""
        pnt = self._ray_pnt
        pnt[0], pnt[1], pnt[2] = x, y, RAY_TOP
        dist = mujoco.mj_ray(
            self.model,
            self.data,
            pnt,
            self._ray_down,
            self._ray_groups[perceived_only],
            1,
            -1,
            self._ray_geom,
        )
        return RAY_TOP - dist if dist >= 0 else float("nan")

    def reset(self, q_api: np.ndarray | None = None) -> None:
        """Place the robot at the scenario start, feet just touching the terrain.

        ``q_api`` (12,) joint angles (default: the reset posture ``initial`` of
        config/sim.yaml). The trunk is yawed by ``start.yaw_deg`` and pitched
        parallel to a sloped floor. Servo back to INITIAL (LIMP), clock to 0, the
        configured pushes (:attr:`pushes`) not yet started.
        """
        m, d = self.model, self.data
        mujoco.mj_resetData(m, d)
        ini = self.cfg.initial
        q = (
            nominal_posture(ini.hip_rx, ini.hip_ry, ini.knee_ry)
            if q_api is None
            else np.asarray(q_api)
        )
        st = self.scenario.start
        slope = np.radians(self.scenario.floor.slope_deg)
        qyaw = np.array(
            [np.cos(np.radians(st.yaw_deg) / 2), 0, 0, np.sin(np.radians(st.yaw_deg) / 2)]
        )
        qpitch = np.array([np.cos(-slope / 2), 0, np.sin(-slope / 2), 0])
        quat = np.zeros(4)
        mujoco.mju_mulQuat(quat, qyaw, qpitch)
        d.qpos[0:3] = (st.x, st.y, RAY_TOP - 1.0)
        d.qpos[3:7] = quat
        d.qpos[self.qpos_adr] = q
        mujoco.mj_kinematics(m, d)
        gaps = []
        for leg in range(NUM_LEGS):
            p = d.xpos[self.foot_body[leg]]
            ground = self.terrain_height(p[0], p[1])
            gaps.append(p[2] - ground - FOOT_RADIUS / np.cos(slope))
        d.qpos[2] -= min(gaps) - PLACE_CLEARANCE
        mujoco.mj_forward(m, d)
        self._rne_tick = -1
        self.tick = 0
        # config/sim.yaml's pushes, then SIM_PUSH's (None: no push, no per-tick work)
        self.pushes: PushSchedule | None = self._push_schedule() if self.cfg.pushes else None
        self.servo.reset()
        self._seed_sensors()
        self._sample_sensors()
        self.sample_foot_force()

    # --- the loop -------------------------------------------------------------
    @property
    def t(self) -> float:
        return self.tick * self.cfg.servo_period

    @property
    def utime(self) -> int:
        return round(self.tick * self.cfg.servo_period * 1e6)

    def receive(self, cmd: ServoCommand) -> bool:
        """A command reaches the robot now (after the link); True if in force."""
        return self.servo.receive(cmd, self.t)

    def step_tick(self) -> None:
        """One 400 Hz servo tick: servo law on the current sample, hold, sample."""
        servo = self.servo
        if servo.compiled.uses_force:
            self.sample_foot_force()
        tau = servo.update_sample(self.tick * self._servo_period, self._x)
        if self._ctrl is None:
            self.data.ctrl[self.act_id] = tau
        if self.pushes is not None:
            self._push_f_W[:] = self.pushes.force_W(self.tick, self.data.qpos)
        mujoco.mj_step(self.model, self.data, nstep=self.substeps)
        self.tick += 1
        self._sample_sensors()

    def push_now(self, impulse_W, duration: float) -> None:
        """Push the trunk from the next servo tick: ``impulse_W`` (3,) [N s] in W over
        ``duration`` [s] (a whole number of servo periods; an operator's push, SIM_PUSH)."""
        if self.pushes is None:
            self.pushes = self._push_schedule()
        self.pushes.add(PushConfig("time", self.t, tuple(float(j) for j in impulse_W), duration))

    def _push_schedule(self) -> PushSchedule:
        """config/sim.yaml's pushes, from where the robot is set down."""
        st = self.scenario.start
        return PushSchedule(self.cfg.pushes, self.cfg.servo_period, (st.x, st.y))

    def step(self, ticks: int) -> None:
        for _ in range(ticks):
            self.step_tick()

    def _sample_sensors(self) -> None:
        """Joint encoders every tick (the servo always needs them)."""
        d = self.data
        self.encoders.measure(
            d.qpos[self.qpos_adr] if self._qpos_j is None else self._qpos_j,
            d.qvel[self.dof_adr] if self._qvel_j is None else self._qvel_j,
            self.q_meas,
            self.qd_meas,
        )

    def sample_foot_force(self) -> np.ndarray:
        """Measure the foot forces now into ``foot_force_meas`` (4, 3) [N], frame L.

        Done every tick while force control is on, else only when a state is
        reported (the value is then used by nobody else): saves 400 Hz work.
        """
        self.foot_sensors.measure(self.foot_force_L(), self.foot_force_meas)
        return self.foot_force_meas

    # --- true quantities (named frames) --------------------------------------
    def _post_constraint(self) -> None:
        """``cfrc_ext`` of the current state (mj_rnePostConstraint), once per tick."""
        if self._rne_tick != self.tick:
            mujoco.mj_rnePostConstraint(self.model, self.data)
            self._rne_tick = self.tick

    def foot_force_L(self) -> np.ndarray:
        """(4, 3) true force of the terrain on each foot in its lower-leg frame L [N]."""
        d = self.data
        self._post_constraint()
        if self._foot_f_W is not None:
            f_W, R_WL = self._foot_f_W, self._foot_R_WL
        else:
            f_W = d.cfrc_ext[self.foot_body, 3:6]  # (4, 3), world axes
            R_WL = d.xmat[self.foot_body].reshape(NUM_LEGS, 3, 3)  # foot axes = lower-leg axes
        np.matmul(f_W[:, None, :], R_WL, out=self._f_L[:, None, :])  # (R_WL^T f_W)^T per leg
        return self._f_L

    def q_true(self) -> np.ndarray:
        return self.data.qpos[self.qpos_adr].copy()

    def qd_true(self) -> np.ndarray:
        return self.data.qvel[self.dof_adr].copy()

    def p_WB(self) -> np.ndarray:
        return self.data.qpos[0:3].copy()

    def quat_WB_xyzw(self) -> np.ndarray:
        return quat_wxyz_to_xyzw(self.data.qpos[3:7])

    def imu_sample(self):
        """Measured (quat_WB (x, y, z, w), w_WB_B [rad/s], specific force in B [m/s^2]),
        lists of floats."""
        w, x, y, z = self.data.qpos[3:7].tolist()
        return self.imu.measure((x, y, z, w), self._R_WB, self._w_WB_B, self._a_WB_W, self._g_W)

    def body_poses(self):
        """True poses in W of trunk, upper legs (hip_ry origin), lower legs (knee):
        (p_WB (3), quat_WB (4), p_WU (4, 3), quat_WU (4, 4), p_WL (4, 3), quat_WL (4, 4));
        quaternions (x, y, z, w)."""
        d = self.data
        return (
            d.xpos[self.trunk_id].copy(),
            d.xquat[self.trunk_id][[1, 2, 3, 0]].copy(),
            d.xpos[self.upper_body].copy(),
            d.xquat[self.upper_body][:, [1, 2, 3, 0]].copy(),
            d.xpos[self.lower_body].copy(),
            d.xquat[self.lower_body][:, [1, 2, 3, 0]].copy(),
        )

    def capture_vicon(self) -> None:
        """Capture a VICON frame now if one is due (call every tick)."""
        t = self.tick * self._servo_period
        if self.vicon.capture_due(t):
            d = self.data
            self.vicon.capture(
                t,
                d.xpos[self.tracked_body],  # fancy index: a copy
                d.xquat.take(self._tracked_xyzw).reshape(-1, 4),
            )

    def proximity(self) -> float:
        """Trunk origin height above the terrain below it [m] (all terrain: a real sensor)."""
        p = self.data.qpos[0:3]
        h = self.terrain_height(p[0], p[1])
        return float(p[2] - h) if np.isfinite(h) else RAY_TOP

    def contacts(self):
        """Ground contact truth: (contact_force_W (4, 3) [N], foot_contact (4,) bool, fallen bool).

        fallen: the trunk box or a shank near its knee (KNEE_CONTACT_RADIUS)
        touches the terrain.
        """
        force_W, foot_contact, fallen = self.contact_truth()
        return np.array(force_W), np.array(foot_contact, bool), fallen

    def contact_truth(self):
        """:meth:`contacts` as plain lists (for sim_truth_t): (force_W (4 x 3), foot_contact
        (4 ints 0/1), fallen). A loop over the few contacts, not array searches."""
        d = self.data
        self._post_constraint()
        force_W = d.cfrc_ext[self.foot_body, 3:6].tolist()
        foot_contact = [0] * NUM_LEGS
        fallen = False
        n = d.ncon
        if n:
            contact = d.contact
            foot_leg, shank_leg, trunk = self._foot_leg, self._shank_leg, self.trunk_geom
            for i, pair in enumerate(contact.geom[:n].tolist()):
                for g in pair:
                    leg = foot_leg.get(g)
                    if leg is not None:
                        foot_contact[leg] = 1
                    elif g == trunk:
                        fallen = True
                    elif not fallen and g in shank_leg:
                        knee = d.xpos[self.lower_body[shank_leg[g]]]
                        dist = float(np.linalg.norm(contact.pos[i] - knee))
                        fallen = dist < KNEE_CONTACT_RADIUS
        return force_W, foot_contact, fallen

    def leg_contact_force_W(self) -> np.ndarray:
        """(4, 3) true force of the terrain on each lower leg, foot and shank together, in W
        [N] (a shank against an obstacle's face too, which no foot sensor sees)."""
        self._post_constraint()
        f = self.data.cfrc_ext
        return f[self.foot_body, 3:6] + f[self.lower_body, 3:6]

    def foot_positions_W(self) -> np.ndarray:
        """(4, 3) foot centres p_WF in W [m]."""
        return self.data.xpos[self.foot_body].copy()

    def qpos_api(self) -> np.ndarray:
        """MuJoCo qpos with the joints in API order (sim_truth_t.qpos)."""
        return self.data.qpos.take(self._qpos_api_idx)

    def qvel_api(self) -> np.ndarray:
        return self.data.qvel.take(self._qvel_api_idx)

    def heightmap(self, perceived_only: bool = True):
        """Terrain on the scenario grid: (x0, y0, resolution, heights (nx, ny)).

        Vertical rays hit perceived terrain only (LD_HEIGHTMAP), or all of it with
        ``perceived_only=False`` (SIM_TERRAIN); cells with none read the floor height.
        """
        hm = self.scenario.heightmap
        nx = int(np.floor((hm.x_max - hm.x_min) / hm.resolution + 1e-9)) + 1
        ny = int(np.floor((hm.y_max - hm.y_min) / hm.resolution + 1e-9)) + 1
        h = np.empty((nx, ny))
        for i in range(nx):
            for j in range(ny):
                z = self.terrain_height(
                    hm.x_min + i * hm.resolution, hm.y_min + j * hm.resolution, perceived_only
                )
                h[i, j] = z if np.isfinite(z) else self.scenario.floor.z
        return hm.x_min, hm.y_min, hm.resolution, h
