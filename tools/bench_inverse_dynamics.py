"""Benchmark the floating-base inverse dynamics (eq. 3, 4, 7) against Pinocchio's computeAllTerms.

``run()`` returns ``{"inverse_dynamics": {...}}`` with the median time per call
[us] of ``FloatingBaseInverseDynamics.solve`` for 3 and 4 stance feet, of
``pinocchio.computeAllTerms`` on the same model and state, and ``ratio`` =
the worse of the two solves over computeAllTerms (target: <= 10). Batches of
the three measurements are interleaved so that clock-frequency changes hit
all of them alike; each figure is the median over batches. As a script it
prints the JSON.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from pathlib import Path

import numpy as np
import pinocchio as pin

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from lddaemon.control import inverse_dynamics as idm  # noqa: E402
from lddaemon.core import robot  # noqa: E402

_LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


def _walking_state(model):
    """A walking posture (knees bent towards each other), trunk slightly tilted, moving."""
    rng = np.random.default_rng(0)
    q = pin.neutral(model)
    q[2] = 0.2
    q[3:7] = pin.Quaternion(pin.exp3(np.array([0.05, -0.03, 0.1]))).coeffs()
    q_api = np.concatenate([[0.0, 0.5 * robot.FORE[leg], -1.0 * robot.FORE[leg]]
                            for leg in range(robot.NUM_LEGS)])
    names = [model.names[j] for j in range(2, model.njoints)]
    ordering = robot.JointOrdering.from_engine_names(names)
    q[robot.NQ_BASE:] = ordering.to_engine(q_api)
    v = rng.normal(0.0, 0.3, model.nv)
    return q, v


def _per_call_us(f, reps: int) -> float:
    t0 = time.perf_counter_ns()
    for _ in range(reps):
        f()
    return (time.perf_counter_ns() - t0) / reps / 1e3


def run(batches: int = 41, reps: int = 500) -> dict:
    """Measure; ``batches`` x ``reps`` calls per figure, median over batches."""
    model = pin.buildModelFromUrdf(str(robot.URDF_PATH), pin.JointModelFreeFlyer())
    data = model.createData()
    q, v = _walking_state(model)
    pin.computeAllTerms(model, data, q, v)
    pin.updateFramePlacements(model, data)
    # Pinocchio's joint order is the API order for this URDF (RigidBodyModel checks it);
    # the timing would not change with a permutation anyway.
    M = np.triu(data.M) + np.triu(data.M, 1).T
    h = data.nle.copy()
    J = [pin.getFrameJacobian(model, data, model.getFrameId(n), _LWA)[:3] for n in robot.FOOT_NAMES]
    Jc3 = np.ascontiguousarray(np.vstack(J[:3]))
    Jc4 = np.ascontiguousarray(np.vstack(J))
    qdd = np.random.default_rng(1).normal(size=robot.NV)
    fbid = idm.FloatingBaseInverseDynamics()

    def naive():  # eq. 4 + 7 with np.linalg.qr/pinv/solve, for reference
        Q, R = np.linalg.qr(Jc4.T, mode="complete")
        b = M @ qdd + h
        A = Q.T[12:, 6:]
        tau = np.linalg.pinv(A) @ (Q.T[12:] @ b)
        r = b.copy()
        r[6:] -= tau
        return np.linalg.solve(R[:12], Q.T[:12] @ r)

    measured = {"id3": lambda: fbid.solve(M, h, Jc3, qdd),
                "id4": lambda: fbid.solve(M, h, Jc4, qdd),
                "cat": lambda: pin.computeAllTerms(model, data, q, v),
                "naive": naive}
    for f in measured.values():  # warm up
        _per_call_us(f, 50)
    samples: dict[str, list[float]] = {key: [] for key in measured}
    for _ in range(batches):
        for key, f in measured.items():
            samples[key].append(_per_call_us(f, reps))
    med = {key: statistics.median(s) for key, s in samples.items()}
    return {"inverse_dynamics": {
        "us_3_feet": round(med["id3"], 3),
        "us_4_feet": round(med["id4"], 3),
        "compute_all_terms_us": round(med["cat"], 3),
        "ratio": round(max(med["id3"], med["id4"]) / med["cat"], 3),
        "naive_pinv_us_4_feet": round(med["naive"], 3),
        "backend": idm.BACKEND,
    }}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--batches", type=int, default=41)
    parser.add_argument("--reps", type=int, default=500)
    args = parser.parse_args(argv)
    print(json.dumps(run(args.batches, args.reps), indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
