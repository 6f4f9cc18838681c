"""A synthetic site record for the ``bench site`` tests: floor vibration that is not a VC curve.

Six casing accelerations with a lightly damped floor resonance, a broadband part and rotations correlated
with the translations, seen by eight single-axis accelerometers on a rigid casing; written in volts.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from scipy import signal

from estimator.rigid_body import sensor_row

#: (name, direction, position [m]) of the eight accelerometers, origin at (0, 0, 0.02).
SENSORS = (
    ("ai0", (1, 0, 0), (0.0, 0.15, 0.0)), ("ai1", (1, 0, 0), (0.0, -0.15, 0.0)),
    ("ai2", (0, 1, 0), (0.15, 0.0, 0.0)), ("ai3", (0, 1, 0), (-0.15, 0.0, 0.05)),
    ("ai4", (0, 0, 1), (0.15, 0.0, 0.0)), ("ai5", (0, 0, 1), (-0.15, 0.1, 0.0)),
    ("ai6", (0, 0, 1), (0.0, -0.15, 0.0)), ("ai7", (0, 1, 0), (0.0, 0.0, 0.1)),
)
ORIGIN_M = (0.0, 0.0, 0.02)
SENSITIVITY_V = 0.1
OFFSET_V = 0.01


def casing_motion(n: int, fs_hz: float, seed: int = 3, level: float = 1.0) -> np.ndarray:
    """a0 (6, n): translations of a floor with a 30 Hz and a 90 Hz resonance plus broadband noise, rotations
    correlated with them [m/s^2, rad/s^2]."""
    rng = np.random.default_rng(seed)
    w = rng.standard_normal((4, n))
    b1, a1 = signal.iirpeak(30.0, 8.0, fs=fs_hz)
    b2, a2 = signal.iirpeak(90.0, 15.0, fs=fs_hz)
    sos = signal.butter(2, [3.0, 400.0], btype="band", fs=fs_hz, output="sos")
    common = signal.lfilter(b1, a1, w[0]) * 0.05 + signal.lfilter(b2, a2, w[1]) * 0.03
    broad = signal.sosfilt(sos, w[2:], axis=1) * 0.004
    a0 = np.vstack([0.5 * common + broad[0], common + 0.5 * broad[1], 0.7 * common - broad[0],
                    2.0 * common, 0.5 * broad[1], -1.0 * broad[0]])
    return level * a0


def sensor_matrix() -> np.ndarray:
    o = np.asarray(ORIGIN_M)
    return np.array([sensor_row(d, np.asarray(p) - o) for _, d, p in SENSORS])


def volts(a0: np.ndarray) -> np.ndarray:
    """The eight sensor voltages (8, n) [V] for casing motion a0."""
    return SENSITIVITY_V * (sensor_matrix() @ a0) + OFFSET_V


def write_map(path: Path, **top) -> Path:
    lines = [f"origin_m = {list(ORIGIN_M)}"]
    lines += [f"{k} = {v!r}" if not isinstance(v, str) else f'{k} = "{v}"' for k, v in top.items()]
    for name, d, p in SENSORS:
        lines += ["", "[[channel]]", f'name = "{name}"', f"direction = {list(map(float, d))}",
                  f"sensitivity_v_per_m_s2 = {SENSITIVITY_V}", f"offset_v = {OFFSET_V}",
                  f"position_m = {list(map(float, p))}"]
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return path


def write_npz(path: Path, v: np.ndarray, fs_hz: float) -> Path:
    np.savez(path, data=np.ascontiguousarray(v.T), fs_hz=fs_hz, channels=np.array([s[0] for s in SENSORS]),
             units=np.array(["V"] * len(SENSORS)))
    return path


def write_tdms(path: Path, v: np.ndarray, fs_hz: float, segment: int = 20000) -> Path:
    """The sensor voltages as an NI DAQ writes them (npTDMS, several segments, ``wf_increment``, volts)."""
    from nptdms import ChannelObject, TdmsWriter

    with TdmsWriter(str(path)) as w:
        for k0 in range(0, v.shape[1], segment):
            w.write_segment([ChannelObject("daq", name, v[i, k0:k0 + segment],
                                           properties={"wf_increment": 1.0 / fs_hz, "unit_string": "V"})
                             for i, (name, _, _) in enumerate(SENSORS)])
    return path


def write_psd_uff(path: Path, f_hz: np.ndarray, phi: np.ndarray, directions: dict[int, str]) -> Path:
    """A UFF 58 PSD file (function type 9, ASCII: pyuff cannot read back its own binary form) holding
    ``phi[k]`` [(m/s^2)^2/Hz] for each direction index ``k`` of ``directions`` (named ``PSD <name>``)."""
    import pyuff

    sets = [pyuff.prepare_58(binary=0, id1=f"PSD {name}", id2="", id3="", id4="", id5="", func_type=9, rsp_node=1,
                             rsp_dir=k + 1, ref_node=1, ref_dir=k + 1, abscissa_spec_data_type=18,
                             abscissa_axis_units_lab="Hz", ordinate_spec_data_type=12,
                             ordinate_axis_units_lab="(m/s^2)^2/Hz", orddenom_spec_data_type=0,
                             orddenom_axis_units_lab="", data=phi[k], x=f_hz)
            for k, name in directions.items()]
    pyuff.UFF(str(path)).write_sets(sets, mode="overwrite")
    return path
