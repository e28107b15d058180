"""The ``lddaemon`` entry point: its help names every ``lddaemon ctl`` command."""

from __future__ import annotations

import argparse

import pytest

from lddaemon.daemon import ctl, main


def test_help_lists_every_ctl_command(capsys):
    # Read from ctl's parser itself (argparse's subcommand action), not from its command_names.
    (commands,) = (a.choices for a in ctl.build_parser()._actions
                   if isinstance(a, argparse._SubParsersAction))
    assert {"goto", "velocity", "status", "watch"} <= set(commands)
    with pytest.raises(SystemExit) as e:
        main.main(["--help"])
    assert e.value.code == 0
    ctl_line = next(ln.strip() for ln in capsys.readouterr().out.splitlines()
                    if ln.strip().startswith("lddaemon ctl "))
    assert ctl_line == "lddaemon ctl {" + ",".join(commands) + "} ..."
