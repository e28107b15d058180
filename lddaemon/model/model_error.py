"""A deliberately wrong controller model: the daemon's belief about LittleDog, perturbed.

The paper's robot ran on "a not high quality" model (partly CAD, partly estimated;
section V), and its Table I b) is what that model achieved. In simulation the plant is
exact, so experiments that ask how the controllers degrade (issue 15 b), issue 17 item 5)
give the *daemon* a wrong model while the simulator stays true. :class:`ModelError`
bounds the error; :meth:`ModelError.draw` draws one wrong robot per seed:

* each rigid body of the Pinocchio model (the trunk and the 12 leg links): mass and
  rotational inertia about its COM scaled together by ``1 + u``, ``u ~ U[-mass, mass]``
  (a uniformly denser or lighter link), and its COM moved by ``U[-com_m, com_m]`` per
  axis of its own frame;
* each joint type's drive estimate (config/robot.yaml: rotor inertia, viscous damping,
  Coulomb friction) scaled by ``1 + u``, ``u ~ U[-drive, drive]``, independently per
  quantity and type: the four motors of one type share one datasheet, so an error in
  the estimate is common to them. Torque limits stay true (the simulator saturates).

Pure numpy in, numpy out; the daemon applies a draw where it builds its model.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from lddaemon.core.robot import JOINTS, RobotConfig

#: The drive estimates a model error scales (fields of robot.MotorParams).
DRIVE_FIELDS = ("rotor_inertia", "damping", "friction")
#: [m] a COM offset bound beyond this is not a model error but another robot.
MAX_COM_M = 0.05


@dataclass(frozen=True)
class ModelErrorDraw:
    """One wrong robot: ``mass_scale`` (n_bodies,) and ``com_offset_m`` (n_bodies, 3) [m]
    per body in the order asked of :meth:`ModelError.draw`; ``drive_scale`` maps
    (joint type, drive field) to its factor."""

    mass_scale: np.ndarray
    com_offset_m: np.ndarray
    drive_scale: dict[tuple[str, str], float]

    def perturb_inertia(self, i: int, mass: float, lever: np.ndarray,
                        inertia_c: np.ndarray) -> tuple[float, np.ndarray, np.ndarray]:
        """Body ``i``'s (mass [kg], COM [m] in its frame, rotational inertia about the COM
        [kg m^2]) as this draw believes them."""
        s = float(self.mass_scale[i])
        return mass * s, lever + self.com_offset_m[i], inertia_c * s

    def robot_config(self, config: RobotConfig) -> RobotConfig:
        """``config`` with the drive estimates scaled (torque limits unchanged)."""
        types = {}
        for joint in JOINTS:
            key = joint.lower()
            motor = getattr(config, key)
            types[key] = replace(motor, **{f: getattr(motor, f) * self.drive_scale[(key, f)]
                                           for f in DRIVE_FIELDS})
        return replace(config, **types)


@dataclass(frozen=True)
class ModelError:
    """Bounds of the controller model's error (module docstring); all zero: the true model.

    ``mass``: fraction [0, 1) of each body's mass and rotational inertia; ``com_m`` [m]:
    per-axis COM offset bound, at most :data:`MAX_COM_M`; ``drive``: fraction [0, 1) of
    each drive estimate; ``seed``: the draw's (a run's seed, so each repetition of an
    experiment meets another wrong robot).
    """

    mass: float = 0.0
    com_m: float = 0.0
    drive: float = 0.0
    seed: int = 0

    def __post_init__(self):
        for name in ("mass", "drive"):
            value = getattr(self, name)
            if not 0.0 <= value < 1.0:
                raise ValueError(f"model error {name} must be a fraction in [0, 1), got {value}")
        if not 0.0 <= self.com_m <= MAX_COM_M:
            raise ValueError(f"model error com_m must be in [0, {MAX_COM_M}] m, got {self.com_m}")

    @property
    def is_zero(self) -> bool:
        return self.mass == 0.0 and self.com_m == 0.0 and self.drive == 0.0

    def describe(self) -> str:
        return (f"masses and inertias +-{100 * self.mass:g} %, COM +-{1e3 * self.com_m:g} mm per axis, "
                f"drive estimates +-{100 * self.drive:g} % (seed {self.seed})")

    def draw(self, n_bodies: int) -> ModelErrorDraw:
        """The wrong robot of :attr:`seed`, for a model of ``n_bodies`` rigid bodies. The
        same seed and bounds give the same draw; the draw of one quantity does not depend
        on the bounds of the others (each has its own stream)."""
        mass_rng, com_rng, drive_rng = (np.random.default_rng([self.seed, stream]) for stream in range(3))
        mass_scale = 1.0 + self.mass * mass_rng.uniform(-1.0, 1.0, n_bodies)
        com = self.com_m * com_rng.uniform(-1.0, 1.0, (n_bodies, 3))
        u = drive_rng.uniform(-1.0, 1.0, (len(JOINTS), len(DRIVE_FIELDS)))
        drive = {(j.lower(), f): 1.0 + self.drive * float(u[a, b])
                 for a, j in enumerate(JOINTS) for b, f in enumerate(DRIVE_FIELDS)}
        return ModelErrorDraw(mass_scale, com, drive)
