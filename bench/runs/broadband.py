"""The broadband run's test plan: an orthogonal periodic multi-sine in force space, and its schedule.

Both ends of the chain build the same plan from ``[experiments.broadband]`` and the sample rate: the
platform's force source (:class:`PeriodicForces`) and the estimator's periodic FRF estimator
(:func:`periodic_frf_estimator`), which needs only the period, the excited bins and the realisation
boundaries, i.e. the test plan, never a model. Sample ``i`` of the run lies in period ``i // N`` and in
realisation ``(i // N) // (transient_periods + periods_per_realisation)``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from bench.experiment_params import BroadbandParams
from estimator.multisine import orthogonal_multisine
from estimator.periodic_frf import PeriodicFrfEstimator, PeriodicFrfParams

#: Inputs of the broadband FRF: the six reconstructed casing accelerations (Eq. 30), CASING_AXES order.
N_INPUTS = 6
#: Outputs of the broadband FRF (the stage's order).
FRF_OUTPUTS: tuple[str, ...] = ("y_act", "y_cor", "s1", "s2")


@dataclass(frozen=True)
class BroadbandPlan:
    """The schedule of one broadband run.

    Attributes
    ----------
    period_samples : int
        Period N [samples].
    bins : ndarray of int
        Excited DFT bins k (line frequencies k fs / N) [-].
    frf : PeriodicFrfParams
        Realisations, transient and used periods.
    n_samples : int
        Samples of the whole run [-].
    """

    period_samples: int
    bins: np.ndarray
    frf: PeriodicFrfParams
    n_samples: int


def broadband_plan(params: BroadbandParams, fs_hz: float) -> BroadbandPlan:
    """The schedule from ``[experiments.broadband]`` at sample rate ``fs_hz`` [Hz]."""
    n = params.period_s * fs_hz
    if abs(n - round(n)) > 1e-9 * n:
        raise ValueError(f"experiments.broadband.period_s * fs_hz = {n} is not an integer number of samples")
    n = int(round(n))
    k0, k1 = int(np.ceil(params.f_min_hz * params.period_s - 1e-9)), int(np.floor(params.f_max_hz * params.period_s + 1e-9))
    if k1 >= n / 2:
        raise ValueError(f"experiments.broadband.f_max_hz = {params.f_max_hz} Hz is not below Nyquist")
    frf = PeriodicFrfParams(params.n_realisations, params.transient_periods, params.periods_per_realisation)
    return BroadbandPlan(n, np.arange(k0, k1 + 1), frf, frf.total_periods * n)


class PeriodicForces:
    """Force/moment commands of the broadband run, ``next(n) -> (6, n)`` [N, N m].

    One period table per realisation (unit RMS per input, :func:`~estimator.multisine.orthogonal_multisine`)
    scaled by ``force_rms``; samples are taken by absolute index, so any block split gives the same
    signal. After the schedule the last realisation continues (the run ends there).
    """

    def __init__(self, params: BroadbandParams, fs_hz: float) -> None:
        self.plan = broadband_plan(params, fs_hz)
        p = self.plan
        table = orthogonal_multisine(N_INPUTS, p.period_samples, p.bins, p.frf.n_realisations,
                                     np.random.default_rng(params.seed))
        self._table = table * np.asarray(params.force_rms)[None, :, None]  # (R, 6, N)
        self._i = 0
        rms = np.sqrt(np.mean(table**2, axis=-1))
        self.crest_factor = np.max(np.max(np.abs(table), axis=-1) / rms, axis=0)

    def next(self, n: int) -> np.ndarray:
        idx = self._i + np.arange(n)
        self._i += n
        period = idx // self.plan.period_samples
        r = np.minimum(period // self.plan.frf.periods_per_block, self.plan.frf.n_realisations - 1)
        return self._table[r, :, idx % self.plan.period_samples].T


def periodic_frf_estimator(params: BroadbandParams, fs_hz: float) -> PeriodicFrfEstimator:
    """The estimator of the broadband run's FRF from the casing accelerations to :data:`FRF_OUTPUTS`."""
    p = broadband_plan(params, fs_hz)
    return PeriodicFrfEstimator(p.frf, fs_hz, p.period_samples, p.bins, N_INPUTS, len(FRF_OUTPUTS))
