"""The line-based COG planner reproduces the claims of the paper's Fig. 2 and 3."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from lddaemon.core import robot
from lddaemon.planning.cog import CogStart, plan_cog
from lddaemon.planning.footholds import StepSequence
from lddaemon.planning.references import com_from_trunk

from .conftest import LOAD_TRANSFER_S, SPEED, standing, steps_to
from .helpers import three_leg_margins

# The COG must keep the margin in force; 1e-9 m allows rounding only: SI and SO
# lie exactly on the margin-shifted diagonals.
MARGIN_TOL = 1e-9
# Spline joins: jumps are rounding of polynomial evaluation (coefficients up to
# ~1e4 for T ~ 0.05 s): position [m], velocity [m/s], acceleration [m/s^2].
JOIN_TOL = (1e-10, 1e-9, 1e-7)
# "Never backward": x velocity [m/s] may dip by rounding only.
BACKWARD_TOL = 1e-9
SPEEDS = (0.03, 0.05, 0.07, 0.09, 0.11)
PERTURBATION = 0.02  # [m] +- foothold perturbation of the issue
DISTANCE = 0.48  # [m] six crawl cycles at the nominal step


def perturbed(seq: StepSequence, perturb: np.ndarray) -> StepSequence:
    """``seq`` with step k's foothold moved by ``perturb[k]`` (2,) [m] from its touch-down on."""
    stances = seq.stances.copy()
    for k, leg in enumerate(seq.legs):
        stances[k + 1:, leg, :2] = stances[k + 1, leg, :2] + perturb[k]
        later = [j for j in range(k + 1, seq.num_steps) if seq.legs[j] == leg]
        if later:
            stances[later[0] + 1:, leg, :2] = seq.stances[later[0] + 1:, leg, :2]
    return StepSequence(seq.legs, stances, seq.yaws)


def make(cfg, v_x=SPEED, step_length=None, perturb=None, distance=DISTANCE):
    p_WF, p_WB = standing(cfg)
    if step_length is not None:
        cfg = dataclasses.replace(cfg, step_length=step_length)
    seq = steps_to(cfg, p_WF, (distance, 0.0, 0.0))
    if perturb is not None:
        seq = perturbed(seq, perturb)
    c0 = com_from_trunk(p_WB[:2], p_WF[:, :2].sum(axis=0))
    cog = plan_cog(seq, CogStart.at_rest(c0, p_WB[2], 0.0), seq.stances[-1][:, :2].mean(axis=0), cfg, v_x)
    return seq, cog


def sway_amplitude(cog, n_skip=2, dt=0.005):
    """Half the peak-to-peak lateral COG motion [m] between SI(n_skip) and SO(P - 1 - n_skip)."""
    t0 = next(ph.t0 for ph in cog.phases if ph.step == 2 * n_skip)
    t1 = next(ph.t1 for ph in cog.phases if ph.step == 2 * (len(cog.so) - 1 - n_skip) + 1)
    y = np.array([cog.spline(t)[0][1] for t in np.arange(t0, t1, dt)])
    return 0.5 * (y.max() - y.min())


@pytest.mark.parametrize("v_x", SPEEDS)
def test_cog_inside_support_triangle_with_margin_flat(cfg, v_x):
    seq, cog = make(cfg, v_x)
    _, margins = three_leg_margins(seq, cog)
    # The margin in force is cfg.margin(alpha v_x), least at full speed (alpha = 1).
    print(f"v_x={v_x}: margin at speed {cfg.margin(v_x) * 1e3:.2f} mm, min {margins.min() * 1e3:.2f} mm")
    assert margins.min() >= cfg.margin(v_x) - MARGIN_TOL


@pytest.mark.parametrize("seed", range(8))
def test_cog_inside_support_triangle_with_perturbed_footholds(cfg, seed):
    rng = np.random.default_rng(seed)
    n_steps = steps_to(cfg, standing(cfg)[0], (DISTANCE, 0.0, 0.0)).num_steps
    perturb = rng.uniform(-PERTURBATION, PERTURBATION, (n_steps, 2))
    seq, cog = make(cfg, perturb=perturb)
    _, margins = three_leg_margins(seq, cog)
    assert margins.min() >= cfg.margin(SPEED) - MARGIN_TOL


@pytest.mark.parametrize("v_x", SPEEDS)
def test_cog_never_moves_backward_for_nominal_steps(cfg, v_x):
    _, cog = make(cfg, v_x)
    vx = np.array([cog.spline(t)[1][0] for t in np.arange(0.0, cog.duration, 0.002)])
    assert vx.min() >= -BACKWARD_TOL


def test_sway_falls_monotonically_with_speed(cfg):
    sway = [sway_amplitude(make(cfg, v)[1]) for v in SPEEDS]
    print("sway [mm] per speed", dict(zip(SPEEDS, np.round(np.array(sway) * 1e3, 2), strict=True)))
    assert all(a > b for a, b in zip(sway, sway[1:], strict=False)), sway


def test_short_steps_give_the_figure_eight(cfg):
    """Fig. 3d: with short steps the COG halts or moves backward between DCOs."""
    _, cog = make(cfg, step_length=0.02, distance=0.12)
    vx = np.array([cog.spline(t)[1][0] for t in np.arange(0.0, cog.duration, 0.002)])
    assert vx.min() <= 0.0
    # ... and the stability margin still holds.
    seq, cog = make(cfg, step_length=0.02, distance=0.12)
    assert three_leg_margins(seq, cog)[1].min() >= cfg.margin(SPEED) - MARGIN_TOL


def test_spline_joins_are_continuous(cfg):
    from lddaemon.planning.splines import eval_quintic
    _, cog = make(cfg)
    s = cog.spline
    worst = np.zeros(3)
    for k in range(1, len(s.times) - 1):
        left = eval_quintic(s.coeffs[k - 1], s.times[k] - s.times[k - 1])
        right = eval_quintic(s.coeffs[k], 0.0)
        worst = np.maximum(worst, [np.abs(a - b).max() for a, b in zip(left, right, strict=True)])
    print("COG join jumps (p, v, a):", worst)
    assert np.all(worst <= JOIN_TOL)


def test_dco_is_midpoint_between_neighbouring_diagonals(cfg):
    """Step 1 against an independent construction for the nominal crawl: by symmetry
    of the staggered gait the DCOs of the middle pairs lie on the trunk's centre line,
    half a step apart."""
    seq, cog = make(cfg)
    mid = cog.dco[1:-2]
    np.testing.assert_allclose(mid[:, 1], 0.0, atol=1e-12)
    np.testing.assert_allclose(np.diff(mid[:, 0]), 0.5 * cfg.step_length, atol=1e-12)


def test_swing_order_is_the_papers(cfg):
    seq, cog = make(cfg)
    swings = [ph.swing_leg for ph in cog.phases if ph.swing_leg >= 0]
    order = list(robot.CRAWL_SWING_ORDER)
    assert swings == (order * len(swings))[:len(swings)]
    # Hind and front swings split the three-leg segment at t_s / 2 with load_transfer_s of
    # four-leg support about it (the middle pairs: the closing half step into the square
    # stance may move the split for its margins); without it, the paper's split.
    for transfer in (LOAD_TRANSFER_S, 0.0):
        seq, cog = make(dataclasses.replace(cfg, load_transfer_s=transfer))
        sw = [ph for ph in cog.phases if ph.swing_leg >= 0][:-2]
        for hind, front in zip(sw[::2], sw[1::2], strict=True):
            assert front.t0 - hind.t1 == pytest.approx(transfer, abs=1e-12)
            assert abs((hind.t1 - hind.t0) - (front.t1 - front.t0)) < 1e-12
