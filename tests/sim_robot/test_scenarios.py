"""Every scenario loads strictly and compiles; its MuJoCo terrain is its config; the published
heightmap is MuJoCo's perceived terrain; every scenario has a goal with ground around it.

The terrain reference here is an independent re-implementation of each feature's top surface
from its config (the plane, a yawed box's top, a log's upper half, a ramp's line, the two
platforms of a gap, a board's cells), compared with MuJoCo's ray casts (mj_ray) at seeded random
points; the seeded draws of blocks, scatter and rocks come from the product's generators (what
is tested is where MuJoCo puts them).
"""

import math

import ldlcm
import mujoco
import numpy as np
import pytest

from lddaemon.core import config, transport
from lddaemon.core.protocol import height_grid_from_message
from sim_robot.main import SimRunner
from sim_robot.scenarios import (
    GOAL_CLEARANCE_M,
    GOAL_PAST_M,
    BlocksFeature,
    BoxFeature,
    CylinderFeature,
    GapFeature,
    RampFeature,
    RocksFeature,
    ScatterFeature,
    Scenario,
    load_scenario,
    scenario_names,
)
from sim_robot.sim import SimRobot
from sim_robot.sim_config import SimConfig
from sim_robot.world import (
    GROUP_PERCEIVED,
    GROUP_UNPERCEIVED,
    blocks_boxes,
    blocks_heights,
    gap_boxes,
    rocks_heights,
    scatter_boxes,
)

EXPECTED = {"flat", "box_3cm", "step", "slope", "rocks", "logs", "gap", "course",
            "barrier", "gap_15cm", "slope_15", "blocks"}
HEIGHT_TOL = 1e-6  # [m] ray-cast against exact geometry (double precision, primitives)
FLOAT32_TOL = 1e-6  # [m] heightmap_t carries float32: 6e-8 relative on heights below 0.5 m
RAMP_JOIN_TOL = 1e-6  # [m] slope_15's plateau height is 0.40 tan 15 deg written to 7 digits
SAMPLES = 600  # random points per scenario


def test_scenarios_present():
    assert EXPECTED <= set(scenario_names())


@pytest.mark.parametrize("name", sorted(EXPECTED))
def test_scenario_compiles(name, sim_cfg, robot_cfg):
    SimRobot(sim_cfg, robot_cfg, load_scenario(name)).step(4)


# --- the independent terrain reference ------------------------------------------------------
def _box_top(b: BoxFeature, x, y):
    c, s = math.cos(math.radians(b.yaw_deg)), math.sin(math.radians(b.yaw_deg))
    u, v = c * (x - b.x) + s * (y - b.y), -s * (x - b.x) + c * (y - b.y)
    return np.where((abs(u) <= b.length / 2) & (abs(v) <= b.width / 2), b.base + b.height, -np.inf)


def _feature_top(f, floor_z, x, y):
    """Top surface z [m] of feature ``f`` at points (x, y) (-inf off it; nan: not modelled)."""
    if isinstance(f, BoxFeature):
        return _box_top(f, x, y)
    if isinstance(f, ScatterFeature | BlocksFeature | GapFeature):
        boxes = (scatter_boxes(f) if isinstance(f, ScatterFeature)
                 else blocks_boxes(f) if isinstance(f, BlocksFeature) else gap_boxes(f, floor_z))
        return np.max([_box_top(b, x, y) for b in boxes], axis=0)
    if isinstance(f, CylinderFeature):
        # axis along y before yaw: u across the axis, v along it
        c, s = math.cos(math.radians(f.yaw_deg)), math.sin(math.radians(f.yaw_deg))
        u, v = c * (x - f.x) + s * (y - f.y), -s * (x - f.x) + c * (y - f.y)
        on = (abs(u) <= f.radius) & (abs(v) <= f.length / 2)
        return np.where(on, f.z + np.sqrt(np.maximum(f.radius**2 - u**2, 0.0)), -np.inf)
    if isinstance(f, RampFeature):
        on = (x >= f.x) & (x <= f.x + f.length) & (abs(y - f.y) <= f.width / 2)
        return np.where(on, f.z + (x - f.x) * math.tan(math.radians(f.slope_deg)), -np.inf)
    if isinstance(f, RocksFeature):  # a triangulated heightfield: checked at its vertices only
        on = (abs(x - f.x) <= f.length / 2) & (abs(y - f.y) <= f.width / 2)
        return np.where(on, np.nan, -np.inf)
    raise TypeError(f)


def reference_height(scen: Scenario, x, y, perceived_only: bool):
    """Terrain z [m] below points (x, y) (arrays): the highest surface (nan where a rock field)."""
    fl = scen.floor
    z = fl.z + x * math.tan(math.radians(fl.slope_deg))
    if perceived_only and not fl.perceived:
        z = np.full_like(x, -np.inf)
    for f in scen.features.values():
        if f.perceived or not perceived_only:
            z = np.maximum(z, _feature_top(f, fl.z, x, y))  # nan propagates
    return z


def _ray(model, data, x, y, perceived_only: bool) -> float:
    groups = np.zeros(6, np.uint8)
    groups[GROUP_PERCEIVED] = 1
    groups[GROUP_UNPERCEIVED] = 0 if perceived_only else 1
    geom = np.zeros(1, np.int32)
    top = 10.0
    d = mujoco.mj_ray(model, data, np.array([x, y, top]), np.array([0.0, 0.0, -1.0]), groups, 1, -1, geom)
    return top - d if d >= 0 else -np.inf


@pytest.mark.parametrize("name", sorted(EXPECTED))
def test_mujoco_terrain_is_the_config(name, sim_cfg, robot_cfg):
    scen = load_scenario(name)
    sim = SimRobot(sim_cfg, robot_cfg, scen)
    hm = scen.heightmap
    rng = np.random.default_rng(14)
    x = rng.uniform(hm.x_min, hm.x_max, SAMPLES)
    y = rng.uniform(hm.y_min, hm.y_max, SAMPLES)
    for perceived_only in (False, True):
        ref = reference_height(scen, x, y, perceived_only)
        got = np.array([_ray(sim.model, sim.data, a, b, perceived_only) for a, b in zip(x, y, strict=True)])
        keep = ~np.isnan(ref)
        assert keep.sum() > SAMPLES // 2
        err = np.abs(got[keep] - ref[keep])
        assert np.all(err < HEIGHT_TOL), (perceived_only, x[keep][err.argmax()], y[keep][err.argmax()])
    for f in scen.features.values():
        if isinstance(f, RocksFeature):  # heightfield vertices sit at the field's heights
            h = rocks_heights(f)
            nrow, ncol = h.shape
            for r, c in ((1, 1), (nrow // 2, ncol // 3), (nrow - 2, ncol - 2), (nrow // 3, ncol // 2)):
                px = f.x - f.length / 2 + c * f.length / (ncol - 1)
                py = f.y - f.width / 2 + r * f.width / (nrow - 1)
                assert abs(_ray(sim.model, sim.data, px, py, False) - (scen.floor.z + h[r, c])) < HEIGHT_TOL


@pytest.mark.parametrize("name", sorted(EXPECTED))
def test_published_heightmap_is_mujocos_perceived_terrain(name, sim_cfg, robot_cfg):
    """The LD_HEIGHTMAP message the daemon gets, decoded as the daemon decodes it, against
    perceived-only ray casts at every grid point (floor height where nothing is hit)."""
    scen = load_scenario(name)
    runner = SimRunner(sim_cfg, robot_cfg, scen, "lockstep", _NullTransport(), 0)
    msg = runner._heightmap_msg
    assert msg is not None  # every shipped scenario perceives its floor
    grid = height_grid_from_message(ldlcm.heightmap_t.decode(msg.encode()))
    sim = runner.sim
    hm = scen.heightmap
    assert (msg.x0, msg.y0, msg.resolution) == (hm.x_min, hm.y_min, hm.resolution)
    h = np.asarray(msg.height, float).reshape(msg.nx, msg.ny)
    for i in range(msg.nx):
        for j in range(msg.ny):
            z = _ray(sim.model, sim.data, hm.x_min + i * hm.resolution, hm.y_min + j * hm.resolution, True)
            assert abs(h[i, j] - (z if np.isfinite(z) else scen.floor.z)) < FLOAT32_TOL, (i, j)
    assert grid is not None


class _NullTransport:
    url = "null://"

    def subscribe(self, *a, **k):
        return None

    def publish(self, *a, **k):
        return None


class _Capture(_NullTransport):
    """The last message published on each channel, through the wire format."""

    def __init__(self):
        self.sent = {}

    def publish(self, channel, msg):
        self.sent[channel] = type(msg).decode(msg.encode())


def test_sim_terrain_is_all_terrain_on_the_heightmap_grid(sim_cfg, robot_cfg):
    """SIM_TERRAIN (for the dashboards, never the daemon): the terrain as it is, on LD_HEIGHTMAP's
    grid, sequence number and time; on the course it holds the unperceived blocks the map lacks."""
    scen = load_scenario("course")
    tp = _Capture()
    runner = SimRunner(sim_cfg, robot_cfg, scen, "lockstep", tp, 0)
    runner.start_lockstep()
    seen, true = tp.sent[transport.CH_HEIGHTMAP], tp.sent[transport.CH_SIM_TERRAIN]
    header = ("x0", "y0", "resolution", "nx", "ny", "seq", "utime")
    assert [getattr(true, k) for k in header] == [getattr(seen, k) for k in header]
    h_true = np.asarray(true.height, float)
    h_seen = np.asarray(seen.height, float)
    x, y = np.meshgrid(true.x0 + true.resolution * np.arange(true.nx),
                       true.y0 + true.resolution * np.arange(true.ny), indexing="ij")
    ref = reference_height(scen, x, y, perceived_only=False)
    assert np.all(np.abs(h_true - ref) < FLOAT32_TOL + HEIGHT_TOL)
    assert np.all(np.abs(h_seen - scen.floor.z) < FLOAT32_TOL)  # the course perceives its floor only
    lo, hi = scen.features["obstacles"].height_range
    unseen = h_true - h_seen
    assert lo - FLOAT32_TOL <= unseen[unseen > 0.005].min() and unseen.max() <= hi + FLOAT32_TOL
    assert (unseen > 0.005).sum() >= scen.features["obstacles"].count  # every block covers a cell or more


def test_unperceived_box_invisible(sim_cfg, robot_cfg):
    sim = SimRobot(sim_cfg, robot_cfg, load_scenario("box_3cm", {"features.obstacle.height": 0.05}))
    assert abs(sim.terrain_height(0.35, 0.0) - 0.05) < HEIGHT_TOL  # physically there
    assert abs(sim.terrain_height(0.35, 0.0, perceived_only=True)) < HEIGHT_TOL
    _, _, _, h = sim.heightmap()
    assert np.all(np.abs(h) < HEIGHT_TOL)


def test_perceived_step_in_heightmap(sim_cfg, robot_cfg):
    sim = SimRobot(sim_cfg, robot_cfg, load_scenario("step"))
    x0, y0, res, h = sim.heightmap()
    i, j = round((0.75 - x0) / res), round((0.0 - y0) / res)
    assert abs(h[i, j] - 0.05) < HEIGHT_TOL and abs(h[0, 0]) < HEIGHT_TOL


# --- the new terrain, as specified ----------------------------------------------------
def test_barrier_is_8cm_and_can_be_stepped_on(sim_cfg, robot_cfg):
    b = load_scenario("barrier").features["barrier"]
    assert b.perceived and b.height == pytest.approx(0.08)
    assert 0.04 <= b.length <= 0.10  # a top a foot (2 cm) can stand on, thin enough to step over
    sim = SimRobot(sim_cfg, robot_cfg, load_scenario("barrier", {"features.barrier.height": 0.11}))
    assert sim.terrain_height(b.x, 0.0, perceived_only=True) == pytest.approx(0.11, abs=HEIGHT_TOL)


def test_gap_15cm_is_a_pit_a_foot_cannot_stand_in(sim_cfg, robot_cfg):
    from lddaemon.core.robot import FOOT_X

    scen = load_scenario("gap_15cm")
    g = scen.features["gap"]
    assert g.perceived and g.width == pytest.approx(0.15)
    sim = SimRobot(sim_cfg, robot_cfg, scen)
    assert sim.terrain_height(g.x + g.width / 2, 0.0, perceived_only=True) == pytest.approx(scen.floor.z)
    # deeper than a straight leg reaches below the hip (thigh + shank): a foot in it is a fall
    leg_reach = 0.0751 + math.hypot(FOOT_X, 0.0985)
    assert g.top - scen.floor.z > leg_reach
    # the robot starts on the near platform, all four feet on it
    assert np.all(sim.foot_positions_W()[:, 0] < g.x - 0.05)
    # the gap is one number; the computed goal follows the far edge
    wide = load_scenario("gap_15cm", {"features.gap.width": 0.25})
    assert wide.goal_pose[0] == pytest.approx(g.x + 0.25 + GOAL_PAST_M)


def test_slope_15_goes_up_and_down_at_15_deg(sim_cfg, robot_cfg):
    scen = load_scenario("slope_15")
    sim = SimRobot(sim_cfg, robot_cfg, scen)
    up, plateau, down = (scen.features[k] for k in ("up", "plateau", "down"))
    assert (up.slope_deg, down.slope_deg) == (15.0, -15.0)
    assert plateau.base + plateau.height == pytest.approx(up.z_end, abs=RAMP_JOIN_TOL)
    assert down.z == pytest.approx(up.z_end, abs=RAMP_JOIN_TOL)
    assert down.z_end == pytest.approx(0.0, abs=RAMP_JOIN_TOL)
    dx = 0.01
    for ramp, sign in ((up, 1), (down, -1)):
        for x in np.linspace(ramp.x + 0.02, ramp.x + ramp.length - 0.03, 6):
            dz = sim.terrain_height(x + dx, 0.1, True) - sim.terrain_height(x, 0.1, True)
            assert math.degrees(math.atan2(dz, dx)) == pytest.approx(sign * 15.0, abs=1e-3)
    assert np.all(sim.foot_positions_W()[:, 0] < up.x)  # starts on the flat


def test_blocks_board_covers_the_path_with_different_heights(sim_cfg, robot_cfg):
    scen = load_scenario("blocks")
    f = scen.features["board"]
    h = blocks_heights(f)
    assert f.perceived and h.min() >= 0.02 and h.max() <= 0.06
    # the feet walk at y = +-stance_width/2 = +-0.075 m: the board is wider than the stance
    assert f.y - f.width / 2 < -0.15 and f.y + f.width / 2 > 0.15
    # neighbouring blocks differ: a foot stepping 8 cm lands on another height (> 5 mm apart
    # for most steps)
    assert np.mean(np.abs(np.diff(h, axis=0)) > 0.005) > 0.7
    # the same board for the same seed (seeded), another for another
    assert np.array_equal(h, blocks_heights(f))
    other = load_scenario("blocks", {"features.board.seed": 4}).features["board"]
    assert not np.array_equal(h, blocks_heights(other))


# --- goals ---------------------------------------------------------------------------------
@pytest.mark.parametrize("name", sorted(EXPECTED))
def test_goal_past_the_last_feature_with_ground_around_it(name, sim_cfg, robot_cfg):
    scen = load_scenario(name)
    x, y, _ = scen.goal_pose
    end = scen.features_end_x()
    if end is not None:
        assert x >= end + GOAL_PAST_M - 1e-9
    sim = SimRobot(sim_cfg, robot_cfg, scen)
    dx, dy = GOAL_CLEARANCE_M
    hm = scen.heightmap
    assert hm.x_min <= x - dx and x + dx <= hm.x_max and hm.y_min <= y - dy and y + dy <= hm.y_max
    # perceived, finite ground everywhere around the goal, level within the floor's slope
    zs = [sim.terrain_height(x + a, y + b, True)
          for a in np.linspace(-dx, dx, 11) for b in np.linspace(-dy, dy, 7)]
    assert np.all(np.isfinite(zs))
    slope = math.tan(math.radians(scen.floor.slope_deg))
    assert max(zs) - min(zs) <= 2 * dx * slope + HEIGHT_TOL


# --- validation ----------------------------------------------------------------------------
def test_strict_loading(tmp_path):
    text = (config.CONFIG_DIR / "sim.yaml").read_text() + "\nnope: 1\n"
    (tmp_path / "sim.yaml").write_text(text)
    with pytest.raises(config.ConfigError, match="unknown key"):
        config.load(SimConfig, tmp_path / "sim.yaml")
    with pytest.raises(config.ConfigError):
        load_scenario("box_3cm", {"features.obstacle.colour": 1})


@pytest.mark.parametrize("name, overrides, message", [
    ("gap", {"features.gap.width": 0.0}, "gap width and across must be > 0"),
    ("gap", {"features.gap.x_to": 0.4}, "x_from < x < x \\+ width < x_to"),
    ("gap", {"floor.z": 0.0}, "a gap needs a level floor"),
    ("slope_15", {"features.up.slope_deg": 50.0}, "ramp slope_deg must be in"),
    ("slope_15", {"features.up.length": -0.1}, "ramp length and width must be > 0"),
    ("blocks", {"features.board.length": 1.23}, "not a whole number of cells"),
    ("blocks", {"features.board.height_range": [0.05, 0.02]}, "0 < low <= high"),
    ("flat", {"goal": None}, "needs an explicit goal"),
    ("flat", {"goal.x": 2.4}, "does not cover the goal"),
])
def test_bad_geometry_is_refused_with_a_clear_error(name, overrides, message):
    with pytest.raises(config.ConfigError, match=message):
        load_scenario(name, overrides)


def test_the_readme_lists_every_shipped_scenario():
    from lddaemon.core.robot import REPO_ROOT

    readme = (REPO_ROOT / "README.md").read_text()
    table = readme[readme.index("## Scenarios"):readme.index("## Measured")]
    for name in scenario_names():
        assert f"| `{name}` |" in table, name
