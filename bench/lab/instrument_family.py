"""A seeded family of as-built instruments, and the schedules of shorter broadband runs, for the modal
identification's acceptance test and benchmark (``tests/bench/runs/test_modal_family.py``,
``benchmarks/identification.py``).

Instrument k draws every natural frequency independently within +-``spread`` of a base column (Table 1's
experiment column, or the FEM's own frequencies) and every damping ratio within ``zeta_range``, all
uniform, from ``numpy.random.default_rng([seed, k])``.
"""

from __future__ import annotations

import time
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from bench.config import merge
from bench.lab.executor import run_in_process
from bench.report.tables import table1
from bench.runs.setup import campaign_runs, lab_setup

#: Broadband schedules of the benchmark's shorter runs, by nominal length [s]: the minimum of 7
#: realisations (one degree of freedom for the nonlinear-distortion estimate), 2 used periods each.
SHORT_SCHEDULES: dict[int, dict[str, Any]] = {
    20: {"period_s": 0.5, "n_realisations": 7, "transient_periods": 3, "periods_per_realisation": 2},  # 17.5 s
    60: {"period_s": 1.0, "n_realisations": 7, "transient_periods": 6, "periods_per_realisation": 2},  # 56 s
}


def draw_instruments(base_hz: Sequence[float], n: int, seed: int, spread: float = 0.12,
                     zeta_range: tuple[float, float] = (0.001, 0.005)) -> list[tuple[np.ndarray, np.ndarray]]:
    """``n`` instruments as (natural frequencies [Hz], damping ratios [-])."""
    base = np.asarray(base_hz, dtype=float)
    out = []
    for k in range(n):
        rng = np.random.default_rng([seed, k])
        f = base * rng.uniform(1 - spread, 1 + spread, base.size)
        zeta = rng.uniform(*zeta_range, base.size)
        out.append((f, zeta))
    return out


def instrument_config(cfg: Mapping[str, Any], f_hz: np.ndarray, zeta: np.ndarray,
                      broadband: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """``cfg`` with the instrument's as-built frequencies and damping (and a broadband schedule)."""
    over: dict[str, Any] = {"meter": {"as_built": {"natural_frequencies_hz": [float(v) for v in f_hz],
                                                   "damping_ratios": [float(v) for v in zeta]}}}
    if broadband:
        over["experiments"] = {"broadband": dict(broadband)}
    return merge(cfg, over)


def truth_in_matching_order(mode_types: Sequence[str], nominal_hz: Sequence[float],
                            truth_hz: Sequence[float], truth_zeta: Sequence[float]) -> tuple[np.ndarray, np.ndarray]:
    """The truth each nominal mode is to be compared with: the modes are named by type and by order
    within the type, so when two drawn frequencies of one type cross, the names follow the frequency order."""
    types = np.asarray(mode_types)
    f_out, z_out = np.empty(len(truth_hz)), np.empty(len(truth_hz))
    for t in set(mode_types):
        idx = np.flatnonzero(types == t)
        by_nominal = idx[np.argsort(np.asarray(nominal_hz)[idx])]
        by_truth = idx[np.argsort(np.asarray(truth_hz)[idx])]
        f_out[by_nominal] = np.asarray(truth_hz)[by_truth]
        z_out[by_nominal] = np.asarray(truth_zeta)[by_truth]
    return f_out, z_out


def identification_errors(rows: Sequence[Mapping[str, Any]], f_true: np.ndarray,
                          zeta_true: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Relative errors of Table 1's identified frequencies and damping ratios [-] (inf: not identified)."""
    f = np.array([np.inf if r["experiment_hz"] is None else r["experiment_hz"] for r in rows])
    z = np.array([np.inf if r["experiment_damping_ratio"] is None else r["experiment_damping_ratio"] for r in rows])
    return np.abs(f / f_true - 1), np.abs(z / zeta_true - 1)


def identify_instrument(cfg: Mapping[str, Any], f_hz: np.ndarray, zeta: np.ndarray,
                        broadband: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """The campaign's broadband run in process for one instrument, then Table 1; its errors against the
    truth. Returns ``rows`` (Table 1), ``f_err``, ``zeta_err`` (relative, per mode), ``run_s`` (the
    run's length [s]) and ``wall_s`` (run + identification [s])."""
    t0 = time.perf_counter()
    setup = lab_setup(instrument_config(cfg, f_hz, zeta, broadband))
    spec = next(r for r in campaign_runs(setup) if r.name == "broadband")
    result = run_in_process(setup, spec)
    rows = table1(setup, result)["modes"]
    wall = time.perf_counter() - t0
    f_true, z_true = truth_in_matching_order(setup.nominal.mode_types, setup.nominal.frequencies_hz, f_hz, zeta)
    f_err, z_err = identification_errors(rows, f_true, z_true)
    return {"rows": rows, "f_err": f_err, "zeta_err": z_err, "run_s": result.duration_s, "wall_s": wall}
