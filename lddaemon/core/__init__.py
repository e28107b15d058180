"""The robot and wire kernel that both processes use: the daemon and the simulated robot.

* :mod:`~lddaemon.core.robot`: LittleDog's constants, the API leg/joint ordering and
  the conversions to Pinocchio's and MuJoCo's orderings;
* :mod:`~lddaemon.core.protocol`: the robot protocol's rules over the ``ldlcm``
  messages (validators, safe constructors, numpy <-> message helpers);
* :mod:`~lddaemon.core.transport`: the only code that talks to LCM (and the one
  default LCM URL);
* :mod:`~lddaemon.core.config`: strict YAML -> frozen dataclass loading;
* :mod:`~lddaemon.core.logsetup`: one-line log records for a terminal or journald.

It imports nothing else of the project (tests/test_architecture.py): a hardware
bridge can use it as ``sim_robot`` does, without the controller.
"""
