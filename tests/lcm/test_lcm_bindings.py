"""The wire contract (lcmtypes/*.lcm) and its checked-in Python bindings."""

from __future__ import annotations

import re

import ldlcm
import numpy as np
import pytest

from .lcm_helpers import as_plain, gen_lcmtypes, random_message

SOURCES = gen_lcmtypes.lcm_sources()
TYPE_NAMES = [p.stem for p in SOURCES]
TYPES = [getattr(ldlcm, n) for n in TYPE_NAMES]
N_RANDOM = 50  # random messages per type


def test_checked_in_bindings_match_a_fresh_generation():
    stale = gen_lcmtypes.stale_files()
    assert not stale, f"lcmtypes/ldlcm is stale ({stale}): run `make lcmtypes`"


def test_every_lcm_file_defines_the_struct_it_is_named_after():
    for path in SOURCES:
        text = path.read_text()
        assert re.search(r"^\s*package ldlcm;", text, re.M), path.name
        assert re.search(rf"^struct {path.stem}\b", text, re.M), path.name


def test_comments_precede_fields():
    # lcm-gen attaches a comment to the *next* declaration: a trailing comment
    # would document the following field in every generated language.
    for path in SOURCES:
        for n, line in enumerate(path.read_text().splitlines(), 1):
            code = line.split("//", 1)[0]
            assert not ("//" in line and code.strip()), f"{path.name}:{n}: trailing comment"


@pytest.mark.parametrize("msg_type", TYPES, ids=TYPE_NAMES)
def test_every_message_carries_utime_and_a_sequence_number(msg_type):
    assert msg_type.__slots__[:2] == ["utime", "seq"]
    assert msg_type.__typenames__[:2] == ["int64_t", "int64_t"]


def test_a_command_names_the_state_it_was_computed_from():
    slots = ldlcm.robot_command_t.__slots__
    assert "state_seq" in slots and "state_utime" in slots
    slots = ldlcm.robot_state_t.__slots__
    assert "command_seq" in slots and "command_utime" in slots


@pytest.mark.parametrize("msg_type", TYPES, ids=TYPE_NAMES)
def test_round_trip_with_random_values(msg_type):
    rng = np.random.default_rng(sum(map(ord, msg_type.__name__)))
    for _ in range(N_RANDOM):
        msg = random_message(msg_type, rng)
        data = msg.encode()
        back = msg_type.decode(data)
        for name in msg_type.__slots__:
            assert as_plain(getattr(back, name)) == as_plain(getattr(msg, name)), name
        assert back.encode() == data


def test_fingerprints_are_distinct():
    fps = {t._get_packed_fingerprint() for t in TYPES}
    assert len(fps) == len(TYPES)
