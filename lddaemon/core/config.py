"""Strict YAML -> frozen dataclass loading (the only place config files are read).

Config dataclasses are declared next to the code they configure (pure modules
declare plain frozen dataclasses; this module does the I/O). Loading is
strict: a missing key (even one whose field has a default), an unknown key or a value of the wrong type raises
:class:`ConfigError` naming the file and the dotted key. Validation in a
dataclass's ``__post_init__`` raises ``ValueError``; the loader re-raises it
with the file and key.

Overrides use dotted keys, e.g. ``{"gains.hg.kp_hip_rx": 12.0}``, applied to
the YAML tree before conversion (so they are checked the same way).
"""

from __future__ import annotations

import dataclasses
import os
import types
import typing
from pathlib import Path
from typing import Any, TypeVar

import yaml

from lddaemon.core.robot import CONFIG_DIR

T = TypeVar("T")


class ConfigError(ValueError):
    """A config file or override is invalid; the message names file and key."""


def config_path(name: str) -> Path:
    """The file of a config ``name`` (``.yaml`` added if missing): a bare name ("robot") is
    ``config/robot.yaml`` whatever the working directory (a stray ``robot.yaml`` there
    must not replace it silently); a path ("./robot.yaml", "/etc/ld/robot.yaml") is
    used as given."""
    p = Path(name)
    if p.suffix not in (".yaml", ".yml"):
        p = p.with_suffix(".yaml")
    return p if os.path.dirname(name) else CONFIG_DIR / p  # the raw text: Path drops "./"


def read_yaml(path: Path) -> Any:
    try:
        with open(path) as f:
            return yaml.safe_load(f)
    except FileNotFoundError as e:
        raise ConfigError(f"{path}: file not found") from e
    except yaml.YAMLError as e:
        raise ConfigError(f"{path}: invalid YAML: {e}") from e


def apply_overrides(tree: dict, overrides: dict[str, Any] | None, source: str) -> dict:
    """Set dotted ``key: value`` pairs in a nested dict (keys must already exist)."""
    for dotted, value in (overrides or {}).items():
        node = tree
        parts = dotted.split(".")
        for part in parts[:-1]:
            if not isinstance(node, dict) or part not in node:
                raise ConfigError(f"{source}: override '{dotted}': no key '{part}'")
            node = node[part]
        if not isinstance(node, dict) or parts[-1] not in node:
            raise ConfigError(f"{source}: override '{dotted}': no such key")
        node[parts[-1]] = value
    return tree


def parse_overrides(items: list[str]) -> dict[str, Any]:
    """Command-line ``KEY=VALUE`` items (VALUE parsed as YAML) as a dotted-key dict."""
    out = {}
    for item in items:
        key, sep, value = item.partition("=")
        if not sep:
            raise ConfigError(f"--set expects KEY=VALUE, got {item!r}")
        out[key] = yaml.safe_load(value)
    return out


def load(cls: type[T], name: str | Path, overrides: dict[str, Any] | None = None) -> T:
    """Load ``config/<name>.yaml`` (or a path) into dataclass ``cls``, strictly."""
    path = config_path(str(name))
    tree = read_yaml(path)
    if tree is None:
        tree = {}
    apply_overrides(tree, overrides, str(path))
    return from_tree(cls, tree, source=str(path))


def from_tree(cls: type[T], tree: Any, source: str, key: str = "") -> T:
    """Convert a parsed YAML tree to ``cls``; errors name ``source`` and ``key``."""
    return _convert(cls, tree, source, key)


def _where(source: str, key: str) -> str:
    return f"{source}: key '{key}'" if key else source


def _convert(tp: Any, value: Any, source: str, key: str) -> Any:
    origin = typing.get_origin(tp)
    args = typing.get_args(tp)
    if dataclasses.is_dataclass(tp):
        return _convert_dataclass(tp, value, source, key)
    if origin in (typing.Union, types.UnionType):
        if value is None and type(None) in args:
            return None
        tagged = _tagged_members(args, value)
        if tagged is not None:  # a tagged union: convert to the one member the tag names
            if value["type"] not in tagged:
                raise ConfigError(f"{_where(source, key + '.type' if key else 'type')}: "
                                  f"{value['type']!r} is not one of {sorted(tagged)}")
            return _convert(tagged[value["type"]], value, source, key)
        errors = []
        for arg in args:
            if arg is type(None):
                continue
            try:
                return _convert(arg, value, source, key)
            except ConfigError as e:
                errors.append(str(e))
        raise ConfigError("; ".join(errors))
    if origin is typing.Literal:
        if value not in args:
            raise ConfigError(f"{_where(source, key)}: {value!r} is not one of {list(args)}")
        return value
    if origin is tuple:
        if not isinstance(value, list | tuple):
            raise ConfigError(f"{_where(source, key)}: expected a list, got {value!r}")
        if len(args) == 2 and args[1] is Ellipsis:
            return tuple(_convert(args[0], v, source, f"{key}[{i}]") for i, v in enumerate(value))
        if len(args) != len(value):
            raise ConfigError(f"{_where(source, key)}: expected {len(args)} items, got {len(value)}")
        return tuple(_convert(a, v, source, f"{key}[{i}]")
                     for i, (a, v) in enumerate(zip(args, value, strict=True)))
    if origin is dict:
        if not isinstance(value, dict):
            raise ConfigError(f"{_where(source, key)}: expected a mapping, got {value!r}")
        return {str(k): _convert(args[1], v, source, f"{key}.{k}" if key else str(k))
                for k, v in value.items()}
    if tp is float:
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise ConfigError(f"{_where(source, key)}: expected a number, got {value!r}")
        return float(value)
    if tp is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigError(f"{_where(source, key)}: expected an integer, got {value!r}")
        return value
    if tp is bool:
        if not isinstance(value, bool):
            raise ConfigError(f"{_where(source, key)}: expected true/false, got {value!r}")
        return value
    if tp is str:
        if not isinstance(value, str):
            raise ConfigError(f"{_where(source, key)}: expected a string, got {value!r}")
        return value
    if tp is Any:
        return value
    raise ConfigError(f"{_where(source, key)}: unsupported config type {tp!r}")


def _tagged_members(args: tuple, value: Any) -> dict[str, Any] | None:
    """For a mapping with a ``type`` key and a union of dataclasses that each have a
    ``type: Literal[...]`` field: {tag: member}, so that an error names the fields of the
    member the tag picks, not of every alternative. None otherwise."""
    if not isinstance(value, dict) or "type" not in value:
        return None
    members = [a for a in args if a is not type(None)]
    if not all(dataclasses.is_dataclass(a) for a in members):
        return None
    tags = [typing.get_type_hints(a).get("type") for a in members]
    if not all(typing.get_origin(t) is typing.Literal for t in tags):
        return None
    return {tag: a for a, t in zip(members, tags, strict=True) for tag in typing.get_args(t)}


def _convert_dataclass(cls: Any, value: Any, source: str, key: str) -> Any:
    if not isinstance(value, dict):
        raise ConfigError(f"{_where(source, key)}: expected a mapping for {cls.__name__}, got {value!r}")
    hints = typing.get_type_hints(cls)
    fields = {f.name: f for f in dataclasses.fields(cls) if f.init}
    unknown = sorted(set(value) - set(fields))
    if unknown:
        sub = f"{key}.{unknown[0]}" if key else unknown[0]
        raise ConfigError(f"{_where(source, sub)}: unknown key (known: {sorted(fields)})")
    kwargs = {}
    for name in fields:
        sub = f"{key}.{name}" if key else name
        if name not in value:
            # Defaults exist for programmatic use (tests); a file must state every key.
            raise ConfigError(f"{_where(source, sub)}: missing key")
        kwargs[name] = _convert(hints[name], value[name], source, sub)
    try:
        return cls(**kwargs)
    except (ValueError, TypeError) as e:
        raise ConfigError(f"{_where(source, key)}: {e}") from e
