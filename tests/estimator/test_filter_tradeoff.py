"""The low-pass trade-off: step-response times against scipy.signal, Eq. 29 per candidate."""

import numpy as np
import pytest
from scipy import signal

from estimator.filter_tradeoff import FilterTradeoffParams, best_filter, filter_tradeoff
from estimator.rms_error import PhaseErrorParams, rms_phase_error
from meter.lowpass import LowPassParams
from meter.paper_model import PaperModelParams, paper_model


def _analog_rise_time(lp: LowPassParams) -> float:
    """10-90 % rise time of the analog prototype from scipy.signal.step (independent of the digital filter)."""
    wc = 2 * np.pi * lp.cutoff_hz
    if lp.kind == "butter":
        b, a = signal.butter(lp.order, wc, analog=True)
    elif lp.kind == "bessel":
        b, a = signal.bessel(lp.order, wc, analog=True, norm="mag")
    else:
        b, a = signal.cheby1(lp.order, lp.ripple_db, wc, analog=True)
    t = np.linspace(0, 40 / lp.cutoff_hz, 40_001)
    _, y = signal.step((b, a), T=t)
    final = b[-1] / a[-1]
    t10 = np.interp(0.1 * final, y[: np.argmax(y >= 0.1 * final) + 1], t[: np.argmax(y >= 0.1 * final) + 1])
    k90 = np.argmax(y >= 0.9 * final)
    t90 = np.interp(0.9 * final, y[k90 - 1:k90 + 1], t[k90 - 1:k90 + 1])
    return t90 - t10


@pytest.mark.parametrize("kind", ["butter", "bessel", "cheby1"])
def test_rise_times_of_the_tradeoff_match_scipy_analog_step(kind):
    trade = FilterTradeoffParams(kind=kind, orders=(1, 2, 3, 5), cutoffs_hz=(2.0, 7.0))
    f = np.arange(2.0, 300.0, 0.5)
    rows = filter_tradeoff(paper_model(PaperModelParams()), f, np.full((6, f.size), 1e-6), PhaseErrorParams(),
                           trade, 1.0)
    assert len(rows) == 8
    for r in rows:
        # the digital filter is the bilinear transform pre-warped at f_c; at 24 kHz it is the analog filter
        assert r.rise_time_s == pytest.approx(_analog_rise_time(r.lowpass), rel=2e-3), r.lowpass


def test_tradeoff_rows_equal_rms_phase_error_per_filter():
    model = paper_model(PaperModelParams())
    f = np.arange(2.0, 400.0, 0.5)
    rng = np.random.default_rng(2)
    b = rng.standard_normal((6, 6)) * 1e-3
    phi = np.einsum("ij,kj,f->ikf", b, b, 1 / (1 + (f / 40) ** 2)).astype(complex)
    params = PhaseErrorParams()
    trade = FilterTradeoffParams(orders=(2, 4), cutoffs_hz=(3.0, 8.0))
    rows = filter_tradeoff(model, f, phi, params, trade, sensitivity_rad_s_per_kg=2.0)
    assert len(rows) == 4
    for r in rows:
        ref = rms_phase_error(model, f, phi, params, r.lowpass)
        # the trade-off's union grid is finer than each filter's own: agreement to the grid's accuracy
        assert r.sigma_rad == pytest.approx(ref.sigma_rad, rel=2e-3)
        assert r.flow_error_kg_s == pytest.approx(r.sigma_rad / 2.0)
    narrow = [r for r in rows if r.lowpass.cutoff_hz == 3.0]
    wide = [r for r in rows if r.lowpass.cutoff_hz == 8.0]
    assert all(n.rise_time_s > w.rise_time_s for n, w in zip(narrow, wide, strict=True))


def test_best_filter_respects_the_response_time_limit():
    rows = filter_tradeoff(paper_model(PaperModelParams()), np.arange(2.0, 300.0, 0.5),
                           np.full((6, 300 * 2 - 4), 1e-6), PhaseErrorParams(),
                           FilterTradeoffParams(orders=(1, 3), cutoffs_hz=(1.0, 5.0, 20.0)), 1.0)
    limit = 0.08
    best = best_filter(rows, limit)
    assert best.rise_time_s <= limit
    assert best.flow_error_kg_s == min(r.flow_error_kg_s for r in rows if r.rise_time_s <= limit)
    assert best_filter(rows, 1e-4) is None
