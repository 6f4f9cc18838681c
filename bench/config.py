"""The bench's one configuration tree: defaults from the parameter dataclasses, user overrides, validation.

Every default, unit and piece of documentation lives in one place: the field of the frozen parameter
dataclass that uses it (declared with :func:`paramdoc.param`; the libraries' ``*Params`` classes and the
bench's own sections below). :class:`BenchConfig` assembles them into the tree, one field per top-level
section. From it come

* :func:`default_config`, the default tree as plain TOML values;
* the shipped ``bench/defaults/*.toml`` (generated: ``python -m bench.config --write-defaults``; a test
  checks that the files equal the generated text);
* :func:`render`, the commented TOML of any tree (``bench config show``).

A user file given with ``--config FILE`` overrides any subset of the tree. Unknown keys, wrong types and
invalid values are rejected with a :class:`ConfigError` that names the dotted key. The numerical libraries
never read this tree: each component takes its frozen parameter dataclass, built from its section with
:func:`build`.
"""

from __future__ import annotations

import argparse
import copy
import dataclasses
from dataclasses import dataclass
import sys
import textwrap
import tomllib
import typing
from collections.abc import Mapping
from importlib import resources
from pathlib import Path
from typing import Any, TypeVar

import numpy as np
import tomli_w
import tomlkit

import paramdoc
from bench.recording.params import RerunParams
from bench.compare_params import DesignCheckParams
from bench.experiment_params import ExperimentsParams
from bench.site_params import SiteSectionParams
from bench.transport.params import TransportParams
from estimator.design_optimisation import OptimiseParams
from estimator.mode_matching import MatchingParams
from estimator.polymax import PolymaxParams
from estimator.rms_error import PhaseErrorParams
from estimator.transmissibility import FrequencyGridParams
from estimator.vibration_criteria import VcSpectrumParams
from estimator.welch import WelchParams
from meter.as_built import AsBuiltParams, SensorNoiseParams
from meter.demodulator import DemodulatorParams
from meter.drive import DriveParams
from meter.fem.params import FemParams
from meter.lowpass import LowPassParams
from meter.origin_shift import OriginSweepParams
from meter.paper_model import PaperModelParams
from paramdoc import documented, param, table
from stewart.excitation import ExcitationParams
from stewart.params import PlatformParams
from vibration_control import ControllerParams

from bench.errors import BadInput

T = TypeVar("T")

DEFAULTS_PACKAGE = "bench.defaults"
#: Width of the generated TOML comment lines [characters].
COMMENT_WIDTH = 105
MODEL_NAMES = ("paper", "fem")


class ConfigError(BadInput, ValueError):
    """An invalid configuration: the message names the offending key and value."""


# ------------------------------------------------------------------------------- the bench's sections
@documented
@dataclass(frozen=True)
class AnalysisParams:
    """Model-side analysis of any meter model: transmissibility (Eq. 25-28, Fig. 5-6), the RMS phase error
    of Eq. 29/33, the origin sweep of Fig. 11b, the vibration-criterion spectra and the design comparison
    and optimisation (``bench compare``).

    SI units: m, s, kg/s; frequencies in Hz.
    """

    phase_error: PhaseErrorParams = table(PhaseErrorParams)
    transmissibility: FrequencyGridParams = table(FrequencyGridParams)
    origin_sweep: OriginSweepParams = table(OriginSweepParams)
    vc: VcSpectrumParams = table(VcSpectrumParams)
    optimise: OptimiseParams = table(OptimiseParams)
    design_check: DesignCheckParams = table(DesignCheckParams)


@documented
@dataclass(frozen=True)
class EstimatorParams:
    """The signal-side estimators (Section 4.1): Welch spectra and transfer functions, and Table 1's modal
    identification (pLSCF with automatic pole selection, LSFD, classification and matching by type). The
    sample rate comes from the data."""

    welch: WelchParams = table(WelchParams)
    polymax: PolymaxParams = table(PolymaxParams)
    matching: MatchingParams = table(MatchingParams)


@documented
@dataclass(frozen=True)
class MeterParams:
    """The Coriolis meter as an instrument (the virtual hardware) and its signal processing.

    SI units: m, s, kg/s, N m; frequencies in Hz.
    """

    hardware_model: str = param(
        "paper", "",
        'The model the virtual hardware is built on ("paper" | "fem"), before the [meter.as_built] changes. '
        "The issue's default: the paper's reduced model with Table 1's experiment frequencies.",
    )
    lowpass: LowPassParams = table(LowPassParams)
    as_built: AsBuiltParams = table(AsBuiltParams)
    sensors: SensorNoiseParams = table(SensorNoiseParams)
    drive: DriveParams = table(DriveParams)
    demodulator: DemodulatorParams = table(DemodulatorParams)

    def __post_init__(self) -> None:
        if self.hardware_model not in MODEL_NAMES:
            raise ValueError(f"hardware_model must be one of {MODEL_NAMES}, got {self.hardware_model!r}")


@documented
@dataclass(frozen=True)
class ModelParams:
    """The nominal meter model, the one the estimator and the reports compare against.

    SI units inside; frequencies in Hz.
    """

    name: str = param(
        "paper", "",
        '"paper": the paper\'s reduced 8-mode model (Table 1, Eq. 11, 18, 19, 26); "fem": the tube-window FEM.',
    )
    paper: PaperModelParams = table(PaperModelParams)

    def __post_init__(self) -> None:
        if self.name not in MODEL_NAMES:
            raise ValueError(f"name must be one of {MODEL_NAMES}, got {self.name!r}")


@documented
@dataclass(frozen=True)
class BenchConfig:
    """The whole configuration tree, one field per top-level section."""

    analysis: AnalysisParams = table(AnalysisParams)
    controller: ControllerParams = table(ControllerParams)
    estimator: EstimatorParams = table(EstimatorParams)
    experiments: ExperimentsParams = table(ExperimentsParams)
    fem: FemParams = table(FemParams)
    meter: MeterParams = table(MeterParams)
    model: ModelParams = table(ModelParams)
    rerun: RerunParams = table(RerunParams)
    site: SiteSectionParams = table(SiteSectionParams)
    platform: PlatformParams = table(PlatformParams)
    excitation: ExcitationParams = table(ExcitationParams)
    transport: TransportParams = table(TransportParams)


#: The generated files of ``bench/defaults``: file name -> the top-level sections it holds.
DEFAULT_FILES: dict[str, tuple[str, ...]] = {
    "analysis.toml": ("analysis",),
    "controller.toml": ("controller",),
    "estimator.toml": ("estimator",),
    "experiments.toml": ("experiments",),
    "fem.toml": ("fem",),
    "meter.toml": ("meter",),
    "model.toml": ("model",),
    "rerun.toml": ("rerun",),
    "site.toml": ("site",),
    "stewart.toml": ("platform", "excitation"),
    "transport.toml": ("transport",),
}


def default_config() -> dict[str, Any]:
    """The default configuration tree (plain TOML values), from the parameter dataclasses' field defaults."""
    return paramdoc.default_tree(BenchConfig)


def validate(tree: Mapping[str, Any]) -> BenchConfig:
    """Build every section of ``tree`` into its dataclass; a :class:`ConfigError` names the first bad key."""
    return build(BenchConfig, tree)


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
    """The effective configuration: defaults, then the TOML file ``path``, then ``overrides``.

    A tree that differs from the defaults is validated at once (every section built into its dataclass),
    so a bad value fails here with a :class:`ConfigError` naming its dotted key, not in the middle of a run.
    """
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
    if path is not None or overrides:
        validate(tree)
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
    except ConfigError:
        raise
    except (ValueError, TypeError) as exc:
        # Messages that start with a field name ("order must be ...") get the full dotted key.
        first = str(exc).split(" ", 1)[0]
        if first in fields and where:
            raise ConfigError(f"invalid config {where}.{exc}") from exc
        raise ConfigError(f"invalid config {where or cls.__name__}: {exc}") from exc


# ------------------------------------------------------------------------------- commented TOML
def rerun_params(cfg: Mapping[str, Any]) -> RerunParams:
    """:class:`RerunParams` from a config tree's ``[rerun]`` section."""
    return build(RerunParams, cfg["rerun"], "rerun")


def transport_params(config_path: str | Path | None = None) -> TransportParams:
    """:class:`TransportParams` of the effective config (defaults, overridden by the TOML file ``config_path``)."""
    return build(TransportParams, load_config(config_path)["transport"], "transport")


def _wrap(text: str, width: int = COMMENT_WIDTH - 2) -> list[str]:
    """Comment lines of ``text``: paragraphs (blank-line separated) wrapped, an empty line between them."""
    lines: list[str] = []
    for k, paragraph in enumerate(p for p in text.split("\n\n") if p.strip()):
        if k:
            lines.append("")
        lines += textwrap.wrap(" ".join(paragraph.split()), width, break_on_hyphens=False, break_long_words=False)
    return lines


def _comment_lines(container: Any, text: str) -> None:
    for line in _wrap(text.replace("``", "")):
        container.add(tomlkit.comment(line))


def _toml_item(value: Any) -> Any:
    item = tomlkit.item(_plain(value))
    if isinstance(item, tomlkit.items.Array) and any(isinstance(v, list) for v in _plain(value)):
        item.multiline(True)
    return item


def _fill(container: Any, cls: type, values: Mapping[str, Any]) -> None:
    """Add the keys of ``cls`` with their values from ``values``, each preceded by its doc, unit inline."""
    fields = paramdoc.config_fields(cls)
    for f in fields:
        if paramdoc.is_table(f):
            continue
        _comment_lines(container, f.metadata[paramdoc.DOC])
        item = _toml_item(values[f.name])
        if f.metadata[paramdoc.UNIT]:
            item.comment(f"[{f.metadata[paramdoc.UNIT]}]")
            item.trivia.comment_ws = "  "
        container.add(f.name, item)
    for f in fields:
        if not paramdoc.is_table(f):
            continue
        sub = tomlkit.table()
        sub_cls = f.metadata[paramdoc.TABLE]
        _comment_lines(sub, "\n\n".join(t for t in (f.metadata[paramdoc.DOC], paramdoc.class_doc(sub_cls)) if t))
        if any(not paramdoc.is_table(g) for g in paramdoc.config_fields(sub_cls)):
            sub.add(tomlkit.nl())
        _fill(sub, sub_cls, values[f.name])
        container.add(f.name, sub)


def render(tree: Mapping[str, Any], sections: tuple[str, ...] | None = None) -> str:
    """The tree (or its top-level ``sections``) as TOML with every key's documentation and unit.

    Each section starts with its class's documentation; each key is preceded by its field's documentation
    and carries its unit as an inline comment (``[-]`` dimensionless). The values are ``tree``'s, so this
    shows the effective config of a run (``bench config show``) as well as the defaults.
    """
    doc = tomlkit.document()
    fields = {f.name: f for f in paramdoc.config_fields(BenchConfig)}
    rule = "-" * (COMMENT_WIDTH - 2)
    for k, name in enumerate(sections or tuple(fields)):
        if k:
            doc.add(tomlkit.nl())
        cls = fields[name].metadata[paramdoc.TABLE]
        doc.add(tomlkit.comment(rule))
        head = paramdoc.class_doc(cls)
        _comment_lines(doc, f"[{name}]: {head[0].lower()}{head[1:]}")
        doc.add(tomlkit.comment(rule))
        t = tomlkit.table()
        _fill(t, cls, tree[name])
        doc.add(name, t)
    # Empty comment lines separate paragraphs; tomlkit writes them as "# ".
    return "\n".join(line.rstrip() for line in tomlkit.dumps(doc).split("\n"))


def default_files() -> dict[str, str]:
    """The generated text of every file of ``bench/defaults``, by file name."""
    tree = default_config()
    header = "# Generated from the parameter dataclasses by `python -m bench.config --write-defaults`: do not edit.\n"
    return {name: header + render(tree, sections) for name, sections in DEFAULT_FILES.items()}


def write_defaults(folder: str | Path | None = None) -> list[Path]:
    """Write :func:`default_files` into ``folder`` (default: the package's ``bench/defaults``)."""
    out = Path(folder) if folder is not None else Path(str(resources.files(DEFAULTS_PACKAGE)))
    written = []
    for name, text in default_files().items():
        path = out / name
        path.write_text(text, encoding="utf-8")
        written.append(path)
    return written


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m bench.config", description="Generate the shipped defaults.")
    parser.add_argument("--write-defaults", action="store_true", help="rewrite bench/defaults/*.toml")
    parser.add_argument("--out", default=None, metavar="DIR", help="folder to write to (default: bench/defaults)")
    args = parser.parse_args(argv)
    if not args.write_defaults:
        parser.print_help()
        return 2
    for path in write_defaults(args.out):
        print(path)
    return 0


if __name__ == "__main__":
    sys.exit(main())
