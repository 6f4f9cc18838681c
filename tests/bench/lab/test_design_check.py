"""The time-domain check of a design: block-size invariance and closure on a spectrum it was not tuned on."""

import dataclasses

import numpy as np
import pytest

from bench.compare_params import DesignCheckParams
from bench.lab.design_check import check_design
from estimator.rms_error import PhaseErrorParams
from meter.as_built import SensorNoiseParams
from meter.demodulator import DemodulatorParams
from meter.drive import DriveParams
from meter.lowpass import LowPassParams
from meter.paper_model import PaperModelParams, paper_model


def _site_psd():
    """Not a VC curve: a_y rising to a plateau, a little a_z, and casing rotation about x and z."""
    f = np.linspace(1.0, 900.0, 1799)
    phi = np.zeros((6, f.size))
    phi[1] = 2e-7 * np.minimum(f / 30.0, 3.0)
    phi[2] = 5e-8
    phi[3] = 4e-4 * np.exp(-f / 200.0)
    phi[5] = 1e-4
    return f, phi


def _run(check, lowpass=LowPassParams()):
    f, phi = _site_psd()
    return check_design(paper_model(PaperModelParams()), f, phi, check, PhaseErrorParams(), lowpass, DriveParams(),
                        DemodulatorParams(), SensorNoiseParams())


def test_same_result_for_any_block_size():
    base = DesignCheckParams(duration_s=2.0, discard_s=0.5, numtaps=2047)
    results = [_run(dataclasses.replace(base, block_size=b)) for b in (240, 1000, 24000)]
    for r in results[1:]:
        assert r.n_samples == results[0].n_samples
        assert r.measured_sigma_rad == pytest.approx(results[0].measured_sigma_rad, rel=1e-9)


def test_closure_on_a_site_spectrum_with_rotations():
    """300 s: ~1 % standard deviation of the measured RMS; 5 % is five of them."""
    r = _run(DesignCheckParams(duration_s=300.0, seed=99), LowPassParams(order=4, cutoff_hz=6.0))
    assert r.locked
    assert r.predicted_realised_sigma_rad == pytest.approx(r.predicted_sigma_rad, rel=0.01)  # the FIR's own error
    assert r.ratio == pytest.approx(1.0, abs=0.05)


def test_bad_input():
    f, phi = _site_psd()
    with pytest.raises(ValueError, match="amplitude_m"):
        check_design(paper_model(PaperModelParams()), f, phi, DesignCheckParams(), PhaseErrorParams(),
                     LowPassParams(), DriveParams(amplitude_m=1e-6), DemodulatorParams(), SensorNoiseParams())
    with pytest.raises(ValueError, match="auto-spectra"):
        check_design(paper_model(PaperModelParams()), f, np.zeros((6, 6, f.size)), DesignCheckParams(),
                     PhaseErrorParams(), LowPassParams(), DriveParams(), DemodulatorParams(), SensorNoiseParams())
