"""Design metrics: the low-pass's step-response time and one design's comparison row."""

import numpy as np
import pytest
from scipy import signal

from estimator.design_metrics import design_metrics, step_response_time_s
from estimator.rms_error import PhaseErrorParams, rms_phase_error
from estimator.vibration_criteria import VcSpectrumParams, vc_psd6
from meter.lowpass import LowPassParams
from meter.paper_model import PaperModelParams, paper_model


def test_first_order_rise_time_is_ln9_over_2pi_fc():
    lp = LowPassParams(order=1, cutoff_hz=5.0)
    assert step_response_time_s(lp, 24000.0) == pytest.approx(np.log(9.0) / (2 * np.pi * 5.0), rel=1e-3)


@pytest.mark.parametrize("kind,order,cutoff", [("butter", 3, 5.0), ("bessel", 4, 8.0), ("butter", 2, 2.0)])
def test_rise_time_against_scipy_step_of_the_analog_prototype(kind, order, cutoff):
    lp = LowPassParams(kind=kind, order=order, cutoff_hz=cutoff)
    w = 2 * np.pi * cutoff
    b, a = (signal.butter(order, w, analog=True) if kind == "butter"
            else signal.bessel(order, w, analog=True, norm="mag"))
    t, y = signal.step((b, a), T=np.linspace(0, 20 / cutoff, 200001))
    rise = np.interp(0.9, y[: np.argmax(y >= 0.9) + 1], t[: np.argmax(y >= 0.9) + 1]) - np.interp(
        0.1, y[: np.argmax(y >= 0.1) + 1], t[: np.argmax(y >= 0.1) + 1])
    assert step_response_time_s(lp, 24000.0) == pytest.approx(rise, rel=2e-3)


def test_design_metrics_agree_with_eq29():
    model = paper_model(PaperModelParams())
    f, phi = vc_psd6("VC-B", VcSpectrumParams())
    params, lp = PhaseErrorParams(), LowPassParams()
    m = design_metrics(model, [("vc:VC-B", f, phi), ("double", f, 4 * phi)], params, lp)
    ref = rms_phase_error(model, f, phi, params, lp)
    assert m.f3_hz == 87.0 and m.mode_types == model.mode_types
    assert m.sensitivity_rad_s_per_kg == ref.sensitivity_rad_s_per_kg
    a, b = m.disturbances
    assert a.sigma_rad == ref.sigma_rad and a.flow_error_kg_s == ref.flow_error_kg_s
    assert b.sigma_rad == pytest.approx(2 * a.sigma_rad, rel=1e-12)
    assert sum(a.variance_share.values()) == pytest.approx(1.0)
    assert a.one_dof_relative_error == pytest.approx(b.one_dof_relative_error, abs=1e-12)
    # An instrument divided by another S: the flow error follows it.
    other = design_metrics(model, [("vc:VC-B", f, phi)], params, lp, sensitivity_rad_s_per_kg=2 * ref.sensitivity_rad_s_per_kg)
    assert other.disturbances[0].flow_error_kg_s == pytest.approx(a.flow_error_kg_s / 2, rel=1e-12)
