"""config/daemon.yaml: a run-time parameter's config value has the run-time bound (one bound)."""

from __future__ import annotations

import pytest

from lddaemon.core.config import ConfigError
from lddaemon.daemon.config import load_configs
from lddaemon.daemon.parameters import SPEED_RANGE, WALK_DISTANCE_RANGE


@pytest.mark.parametrize(("key", "bounds"), [("behaviour.speed_mps", SPEED_RANGE),
                                             ("behaviour.walk_distance_m", WALK_DISTANCE_RANGE)])
def test_the_config_refuses_what_the_run_time_parameter_refuses(key, bounds):
    load_configs("daemon", {key: bounds[1]})  # the upper bound is in range for both
    for bad in (bounds[0] - 0.01, bounds[1] + 0.01):
        with pytest.raises(ConfigError, match=key.split(".")[1]):
            load_configs("daemon", {key: bad})
