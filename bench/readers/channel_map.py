"""The channel map of a site recording (TOML): which channel is which accelerometer, and where.

Format (``bench site RECORD --map MAP.toml``; SI units, positions in any frame fixed to the casing)::

    origin_m = [0.0, 0.0, 0.025]   # the meter model's casing origin in that frame [m] (Section 5.1)
    sample_rate_hz = 24000         # optional: the rate the recorder ran at [Hz], checked against the file
    audio_full_scale_v = 10.0      # WAV/FLAC only: volts at the recorder's digital full scale [V]
    measured = ["a_x", "a_y", "a_z"]   # optional: directions to solve for (default: what the sensors fix)

    [assume]                       # directions not measured: zero unless stated here
    alpha_Rx = { from = "a_y", factor = 2.0 }   # alpha_Rx = 2.0 /m x a_y

    [[channel]]
    name = "ai0"                   # as the file names it
    direction = "y"                # x, y, z, -x, -y, -z, or [nx, ny, nz]
    sensitivity_v_per_m_s2 = 0.1   # [V per m/s^2]; the reading is a = (v - offset_v) / sensitivity
    offset_v = 0.0                 # [V]
    position_m = [0.10, 0.0, 0.0]  # [m]
    unit = "V"                     # the file's unit for this channel: "V" (default), "m/s^2" or "g"
    full_scale_v = 10.0            # optional: the DAQ's input range [V], for the clipping check

Each channel becomes one row [n, r x n] about the origin (:func:`estimator.rigid_body.sensor_row`, with
r = position - origin); :func:`estimator.rigid_body.rigid_combination` gives the six casing accelerations
(Eq. 30). Directions neither measured nor in ``[assume]`` are zero; every assumption is reported.
"""

from __future__ import annotations

import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from bench.errors import BadInput
from estimator.rigid_body import RigidCombination, rigid_combination, sensor_row
from meter.modal import CASING_AXES

#: Standard gravity [m/s^2] (a channel in g).
G_M_S2 = 9.80665
_AXES = {"x": (1.0, 0.0, 0.0), "y": (0.0, 1.0, 0.0), "z": (0.0, 0.0, 1.0)}
_UNIT_ALIASES = {
    "v": "V", "volt": "V", "volts": "V",
    "m/s^2": "m/s^2", "m/s2": "m/s^2", "m/s**2": "m/s^2", "m/s²": "m/s^2", "m s^-2": "m/s^2",
    "g": "g", "fs": "FS",
}
UNITS = ("V", "m/s^2", "g")


class ChannelMapError(BadInput, ValueError):
    """A malformed channel map; the message names the file, the channel and the key."""


def normalise_unit(unit: str | None) -> str | None:
    """The canonical spelling of a unit name ("V", "m/s^2", "g", "FS"), the input itself if unknown."""
    if unit is None:
        return None
    key = unit.strip().lower()
    return _UNIT_ALIASES.get(key, _UNIT_ALIASES.get(key.replace(" ", ""), unit.strip()))


@dataclass(frozen=True)
class MappedChannel:
    """One accelerometer channel of the map.

    Attributes
    ----------
    name : str
    direction : (3,) array
        Unit vector of the sensitive axis.
    position_m : (3,) array
        Position in the map's frame [m].
    sensitivity_v_per_m_s2, offset_v : float
        [V per m/s^2], [V]; used when ``unit`` is V.
    unit : str
        The file's unit of this channel ("V", "m/s^2" or "g").
    full_scale_v : float or None
        The DAQ's range [in the channel's unit], for the clipping check.
    """

    name: str
    direction: np.ndarray
    position_m: np.ndarray
    sensitivity_v_per_m_s2: float
    offset_v: float
    unit: str
    full_scale_v: float | None


@dataclass(frozen=True)
class ChannelMap:
    """A parsed channel map (module docstring)."""

    path: Path
    channels: tuple[MappedChannel, ...]
    origin_m: np.ndarray
    sample_rate_hz: float | None
    audio_full_scale_v: float | None
    combination: RigidCombination

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(c.name for c in self.channels)

    def scale_offset(self, record_units) -> tuple[np.ndarray, np.ndarray]:
        """Per-channel (scale, offset) with a [m/s^2] = scale x (file value) - offset for the given file units
        (already checked by :func:`check_units`)."""
        scale, offset = np.empty(len(self.channels)), np.empty(len(self.channels))
        for k, (c, u) in enumerate(zip(self.channels, record_units, strict=True)):
            volts = self.audio_full_scale_v if u == "FS" else 1.0
            if c.unit == "V":
                scale[k] = volts / c.sensitivity_v_per_m_s2
                offset[k] = c.offset_v / c.sensitivity_v_per_m_s2
            else:
                scale[k] = G_M_S2 if c.unit == "g" else 1.0
                offset[k] = 0.0
        return scale, offset

    def check_units(self, record_path: Path, record_units) -> list[str]:
        """Raise :class:`ChannelMapError` on a unit mismatch; return notes for units the file does not state."""
        notes = []
        for c, u in zip(self.channels, record_units, strict=True):
            fu = normalise_unit(u)
            if fu is None:
                notes.append(f"{record_path.name}: channel {c.name!r} states no unit; taken as {c.unit} (the map's)")
                continue
            if fu == "FS":
                if c.unit != "V":
                    raise ChannelMapError(f"{record_path}: channel {c.name!r}: unit mismatch: audio samples are "
                                          f"fractions of full scale, the map says {c.unit} (use unit = \"V\")")
                if self.audio_full_scale_v is None:
                    raise ChannelMapError(f"{record_path}: channel {c.name!r}: unit mismatch: audio samples are "
                                          f"fractions of full scale; give audio_full_scale_v [V] in {self.path}")
                continue
            if fu != c.unit:
                raise ChannelMapError(f"{record_path}: channel {c.name!r}: unit mismatch: the file says {u!r}, "
                                      f"the map {self.path.name} says {c.unit!r}")
        return notes


def _vec3(where: str, value: Any) -> np.ndarray:
    v = np.asarray(value, dtype=float) if isinstance(value, list) else None
    if v is None or v.shape != (3,) or not np.all(np.isfinite(v)):
        raise ChannelMapError(f"{where}: must be a list of three numbers [m], got {value!r}")
    return v


def _direction(where: str, value: Any) -> np.ndarray:
    if isinstance(value, str):
        s = value.strip().lower()
        sign = -1.0 if s.startswith("-") else 1.0
        axis = s.lstrip("+-")
        if axis not in _AXES:
            raise ChannelMapError(f"{where}: must be x, y, z (optionally signed) or [nx, ny, nz], "
                                  f"got {value!r}")
        return sign * np.array(_AXES[axis])
    v = _vec3(where, value)
    if np.linalg.norm(v) == 0:
        raise ChannelMapError(f"{where}: direction must not be the zero vector")
    return v / np.linalg.norm(v)


def _number(where: str, value: Any, positive: bool = False) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float) or not np.isfinite(value):
        raise ChannelMapError(f"{where}: must be a finite number, got {value!r}")
    if positive and value <= 0:
        raise ChannelMapError(f"{where}: must be positive, got {value!r}")
    return float(value)


_TOP_KEYS = {"origin_m", "sample_rate_hz", "audio_full_scale_v", "measured", "assume", "channel"}
_CHANNEL_KEYS = {"name", "direction", "sensitivity_v_per_m_s2", "offset_v", "position_m", "unit", "full_scale_v"}


def read_channel_map(path: str | Path) -> ChannelMap:
    """Parse and check a channel map; :class:`ChannelMapError` names the file, channel and key."""
    p = Path(path)
    try:
        doc = tomllib.loads(p.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise ChannelMapError(f"{p}: no such channel map") from None
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise ChannelMapError(f"{p}: not valid TOML ({exc})") from None
    unknown = sorted(set(doc) - _TOP_KEYS)
    if unknown:
        raise ChannelMapError(f"{p}: unknown key(s) {unknown} (known: {', '.join(sorted(_TOP_KEYS))})")
    origin = _vec3(f"{p}: origin_m", doc["origin_m"]) if "origin_m" in doc else np.zeros(3)
    fs = _number(f"{p}: sample_rate_hz", doc["sample_rate_hz"], True) if "sample_rate_hz" in doc else None
    afs = (_number(f"{p}: audio_full_scale_v", doc["audio_full_scale_v"], True)
           if "audio_full_scale_v" in doc else None)
    raw = doc.get("channel")
    if not isinstance(raw, list) or not raw:
        raise ChannelMapError(f"{p}: needs at least one [[channel]] table")
    channels = []
    for k, c in enumerate(raw, start=1):
        if not isinstance(c, dict) or not isinstance(c.get("name"), str) or not c["name"]:
            raise ChannelMapError(f"{p}: [[channel]] #{k}: needs a name")
        where = f"{p}: channel {c['name']!r}"
        bad = sorted(set(c) - _CHANNEL_KEYS)
        if bad:
            raise ChannelMapError(f"{where}: unknown key(s) {bad} (known: {', '.join(sorted(_CHANNEL_KEYS))})")
        for key in ("direction", "position_m"):
            if key not in c:
                raise ChannelMapError(f"{where}: missing {key}")
        unit = normalise_unit(c.get("unit", "V"))
        if unit not in UNITS:
            raise ChannelMapError(f"{where}: unit must be one of {UNITS}, got {c.get('unit')!r}")
        if unit == "V" and "sensitivity_v_per_m_s2" not in c:
            raise ChannelMapError(f"{where}: missing sensitivity_v_per_m_s2 (the channel is in V)")
        channels.append(MappedChannel(
            name=c["name"], direction=_direction(f"{where}: direction", c["direction"]),
            position_m=_vec3(f"{where}: position_m", c["position_m"]),
            sensitivity_v_per_m_s2=(_number(f"{where}: sensitivity_v_per_m_s2", c["sensitivity_v_per_m_s2"], True)
                                    if "sensitivity_v_per_m_s2" in c else 1.0),
            offset_v=_number(f"{where}: offset_v", c.get("offset_v", 0.0)), unit=unit,
            full_scale_v=(_number(f"{where}: full_scale_v", c["full_scale_v"], True) if "full_scale_v" in c
                          else None)))
    names = [c.name for c in channels]
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise ChannelMapError(f"{p}: channel(s) {dup} appear more than once")
    measured = doc.get("measured")
    if measured is not None and (not isinstance(measured, list) or not all(m in CASING_AXES for m in measured)):
        raise ChannelMapError(f"{p}: measured must list directions among {', '.join(CASING_AXES)}, got {measured!r}")
    assume: dict[str, tuple[str | None, float]] = {}
    for d, spec in (doc.get("assume") or {}).items():
        where = f"{p}: assume.{d}"
        if d not in CASING_AXES:
            raise ChannelMapError(f"{where}: unknown direction (known: {', '.join(CASING_AXES)})")
        if isinstance(spec, int | float) and not isinstance(spec, bool) and spec == 0:
            assume[d] = (None, 0.0)
        elif isinstance(spec, dict) and set(spec) == {"from", "factor"} and spec["from"] in CASING_AXES:
            assume[d] = (spec["from"], _number(f"{where}.factor", spec["factor"]))
        else:
            raise ChannelMapError(f"{where}: must be 0 or {{ from = DIRECTION, factor = X }}, got {spec!r}")
    rows = np.array([sensor_row(c.direction, c.position_m - origin) for c in channels])
    try:
        comb = rigid_combination(rows, measured, {d: v for d, v in assume.items() if v[0] is not None})
    except ValueError as exc:
        raise ChannelMapError(f"{p}: {exc}") from None
    zero_assumed = {d for d, v in assume.items() if v[0] is None}
    clash = sorted(zero_assumed & set(comb.measured))
    if clash:
        raise ChannelMapError(f"{p}: direction(s) {clash} are both measured and assumed")
    return ChannelMap(path=p, channels=tuple(channels), origin_m=origin, sample_rate_hz=fs,
                      audio_full_scale_v=afs, combination=comb)
