"""Helpers for the LCM tests: wheel paths, random messages of any generated type."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

TOOLS = Path(__file__).resolve().parents[2] / "tools"
if str(TOOLS) not in sys.path:
    sys.path.insert(0, str(TOOLS))

import gen_lcmtypes  # noqa: E402

WHEEL = gen_lcmtypes.wheel_root()

INT_RANGES = {"int8_t": (-128, 127), "int16_t": (-2**15, 2**15 - 1),
              "int32_t": (-2**31, 2**31 - 1), "int64_t": (-2**63, 2**63 - 1)}
MAX_RANDOM_COUNT = 5  # length drawn for variable-size arrays


def _scalar(typename: str, rng: np.random.Generator):
    if typename in INT_RANGES:
        lo, hi = INT_RANGES[typename]
        return int(rng.integers(lo, hi, endpoint=True))
    if typename == "double":
        return float(rng.normal(0.0, 10.0) * 10.0 ** rng.integers(-3, 4))
    if typename == "float":
        # Exactly representable in float32, so the round trip is exact.
        return float(np.float32(rng.normal(0.0, 10.0)))
    if typename == "boolean":
        return bool(rng.integers(0, 2))
    if typename == "byte":
        return int(rng.integers(0, 256))
    if typename == "string":
        alphabet = "abcXYZ019 _-/.,:äöü°µ→"
        return "".join(rng.choice(list(alphabet), size=int(rng.integers(0, 12))))
    raise AssertionError(f"no generator for LCM type {typename}")


def random_message(msg_type: type, rng: np.random.Generator):
    """An instance of a generated LCM type with every field random.

    Variable array lengths are drawn first (LCM declares the count before
    the array), then arrays are filled to the declared dimensions.
    """
    msg = msg_type()
    counts = {d for dims in msg_type.__dimensions__ if dims for d in dims if isinstance(d, str)}
    for name in msg_type.__slots__:
        if name in counts:
            setattr(msg, name, int(rng.integers(0, MAX_RANDOM_COUNT + 1)))
    for name, typename, dims in zip(msg_type.__slots__, msg_type.__typenames__,
                                    msg_type.__dimensions__, strict=True):
        if name in counts:
            continue
        shape = [getattr(msg, d) if isinstance(d, str) else d for d in dims or ()]

        def fill(level: int, typename=typename, shape=shape):
            if level == len(shape):
                return _scalar(typename, rng)
            return [fill(level + 1) for _ in range(shape[level])]

        setattr(msg, name, fill(0))
    return msg


def as_plain(value):
    """Nested lists/tuples -> nested lists (decoded arrays are tuples or lists)."""
    if isinstance(value, list | tuple):
        return [as_plain(v) for v in value]
    return value
