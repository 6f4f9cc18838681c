"""The bench's one configuration tree: documented TOML defaults, user overrides, validation.

The defaults live in the package (``bench/defaults/*.toml``, one file per top-level section, each key
commented with its unit). A user file given with ``--config FILE`` overrides any subset of it. Unknown
keys, wrong types and invalid values are rejected with a :class:`ConfigError` that names the dotted key.

The numerical libraries never read this tree: each component takes a frozen parameter dataclass, built
from its section with :func:`build`.
"""

from __future__ import annotations

import copy
import dataclasses
import tomllib
import typing
from collections.abc import Mapping
from importlib import resources
from pathlib import Path
from typing import Any, TypeVar

import numpy as np
import tomli_w

from bench.errors import BadInput

T = TypeVar("T")

DEFAULTS_PACKAGE = "bench.defaults"


class ConfigError(BadInput, ValueError):
    """An invalid configuration: the message names the offending key and value."""


def default_config() -> dict[str, Any]:
    """The default configuration tree, merged from the package's ``defaults/*.toml`` files."""
    tree: dict[str, Any] = {}
    folder = resources.files(DEFAULTS_PACKAGE)
    for entry in sorted(folder.iterdir(), key=lambda p: p.name):
        if not entry.name.endswith(".toml"):
            continue
        part = tomllib.loads(entry.read_text(encoding="utf-8"))
        for key in part:
            if key in tree:
                raise ConfigError(f"default section {key!r} is defined twice (in {entry.name})")
        tree.update(part)
    return tree


def merge(base: Mapping[str, Any], override: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    """Deep-merge ``override`` into a copy of ``base``; every key of ``override`` must exist in ``base``.

    Integers are accepted where the default is a float; otherwise the type must match the default's.
    """
    out = copy.deepcopy(dict(base))
    for key, value in override.items():
        dotted = f"{prefix}{key}"
        if key not in base:
            known = ", ".join(sorted(base)) or "(none)"
            raise ConfigError(f"unknown config key {dotted!r} (known here: {known})")
        default = base[key]
        if isinstance(default, Mapping):
            if not isinstance(value, Mapping):
                raise ConfigError(f"config key {dotted!r} must be a table, got {value!r}")
            out[key] = merge(default, value, dotted + ".")
        else:
            out[key] = _check_type(dotted, default, value)
    return out


def _check_type(dotted: str, default: Any, value: Any) -> Any:
    if isinstance(default, bool) or isinstance(value, bool):
        if not (isinstance(default, bool) and isinstance(value, bool)):
            raise ConfigError(f"config key {dotted!r} must be {type(default).__name__}, got {value!r}")
        return value
    if isinstance(default, float) and isinstance(value, int):
        return float(value)
    if isinstance(default, list):
        if not isinstance(value, list):
            raise ConfigError(f"config key {dotted!r} must be a list, got {value!r}")
        if default and value and isinstance(default[0], float):
            if not all(isinstance(v, int | float) and not isinstance(v, bool) for v in value):
                raise ConfigError(f"config key {dotted!r} must be a list of numbers, got {value!r}")
            return [float(v) for v in value]
        return value
    if not isinstance(value, type(default)):
        raise ConfigError(f"config key {dotted!r} must be {type(default).__name__}, got {value!r}")
    return value


def load_config(path: str | Path | None = None, overrides: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """The effective configuration: defaults, then the TOML file ``path``, then ``overrides``."""
    tree = default_config()
    if path is not None:
        p = Path(path)
        if not p.is_file():
            raise ConfigError(f"config file {str(p)!r} does not exist")
        try:
            user = tomllib.loads(p.read_text(encoding="utf-8"))
        except tomllib.TOMLDecodeError as exc:
            raise ConfigError(f"config file {str(p)!r} is not valid TOML: {exc}") from exc
        tree = merge(tree, user)
    if overrides:
        tree = merge(tree, overrides)
    return tree


def dumps(tree: Mapping[str, Any]) -> str:
    """The configuration tree as TOML text."""
    return tomli_w.dumps(_plain(tree))


def _plain(value: Any) -> Any:
    if isinstance(value, Mapping):
        return {k: _plain(v) for k, v in value.items()}
    if isinstance(value, tuple | list | np.ndarray):
        return [_plain(v) for v in value]
    if isinstance(value, np.generic):
        return value.item()
    return value


def section(tree: Mapping[str, Any], dotted: str) -> Mapping[str, Any]:
    """The sub-table at ``dotted`` (e.g. ``"meter.as_built"``)."""
    node: Any = tree
    for part in dotted.split("."):
        if not isinstance(node, Mapping) or part not in node:
            raise ConfigError(f"config has no section {dotted!r}")
        node = node[part]
    return node


def build(cls: type[T], table: Mapping[str, Any], where: str = "") -> T:
    """Construct the frozen parameter dataclass ``cls`` from a config table.

    Every field of ``cls`` must be present in ``table``, and ``table`` must not hold keys ``cls`` does
    not know (sub-tables that are dataclass fields are built recursively). Lists become numpy arrays
    where the field's annotation says ``np.ndarray``, tuples where it says ``tuple``. A ``ValueError``
    raised by the dataclass's own validation is re-raised as :class:`ConfigError` naming ``where``.
    """
    if not dataclasses.is_dataclass(cls):
        raise TypeError(f"{cls!r} is not a dataclass")
    hints = typing.get_type_hints(cls)
    fields = {f.name: f for f in dataclasses.fields(cls) if f.init}
    prefix = f"{where}." if where else ""
    unknown = sorted(set(table) - set(fields))
    if unknown:
        raise ConfigError(f"unknown config key {prefix}{unknown[0]!r} for {cls.__name__}")
    kwargs: dict[str, Any] = {}
    for name, f in fields.items():
        if name not in table:
            if f.default is not dataclasses.MISSING or f.default_factory is not dataclasses.MISSING:
                continue
            raise ConfigError(f"missing config key {prefix}{name}")
        value = table[name]
        hint = hints.get(name)
        if dataclasses.is_dataclass(hint) and isinstance(value, Mapping):
            value = build(hint, value, prefix + name)
        elif hint is np.ndarray or (typing.get_origin(hint) is typing.Union and np.ndarray in typing.get_args(hint)):
            value = np.asarray(value, dtype=float)
        elif (typing.get_origin(hint) is tuple or hint is tuple) and isinstance(value, list):
            value = tuple(value)
        kwargs[name] = value
    try:
        return cls(**kwargs)
    except (ValueError, TypeError) as exc:
        raise ConfigError(f"invalid config {where or cls.__name__}: {exc}") from exc
