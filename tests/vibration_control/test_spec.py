"""Specifications: log-log breakpoint PSDs, the PSD/line convention, line grids, validation."""

import numpy as np
import pytest

from vibration_control import ControlSpec, DirectionSpec, LineGrid


def test_psd_is_log_log_between_breakpoints_and_zero_outside():
    d = DirectionSpec(frequencies_hz=[10.0, 100.0, 400.0], levels=[1e-6, 1e-4, 1e-4])
    f = np.array([5.0, 10.0, np.sqrt(10.0 * 100.0), 100.0, 200.0, 400.0, 401.0])
    g = d.psd(f)
    np.testing.assert_allclose(g, [0.0, 1e-6, 1e-5, 1e-4, 1e-4, 1e-4, 0.0], rtol=1e-12)


def test_line_amplitudes_give_the_psd_integral_as_mean_square():
    """A multi-sine with A_k = sqrt(2 G df) has mean square sum G df = the integral of G."""
    grid = LineGrid.spanning(2000.0, 0.5, 20.0, 300.0)
    d = DirectionSpec(frequencies_hz=[20.0, 300.0], levels=[3e-5, 3e-5])
    spec = ControlSpec(x=d)
    amp = spec.line_amplitudes(grid.f_hz, grid.df_hz)[0]
    n = grid.period_samples
    t = np.arange(n) / grid.fs_hz
    phase = np.random.default_rng(3).random(amp.size) * 2 * np.pi
    x = np.sum(amp[:, None] * np.cos(2 * np.pi * grid.f_hz[:, None] * t + phase[:, None]), axis=0)
    assert np.mean(x**2) == pytest.approx(3e-5 * grid.df_hz * grid.bins.size, rel=1e-9)
    assert np.mean(x**2) == pytest.approx(3e-5 * (300.0 - 20.0), rel=0.01)


def test_line_grid_spanning():
    g = LineGrid.spanning(24000.0, 0.05, 1.0, 550.0)
    assert g.period_samples == 480000 and g.period_s == pytest.approx(20.0)
    assert g.f_hz[0] == pytest.approx(1.0) and g.f_hz[-1] == pytest.approx(550.0)
    assert g.bins.size == 10981
    with pytest.raises(ValueError, match="whole number"):
        LineGrid.spanning(24000.0, 0.07, 1.0, 550.0)


@pytest.mark.parametrize("kwargs, match", [
    ({"frequencies_hz": [10.0, 5.0], "levels": [1.0, 1.0]}, "increase strictly"),
    ({"frequencies_hz": [10.0, 20.0], "levels": [1.0]}, "same length"),
    ({"frequencies_hz": [10.0, 20.0], "levels": [1.0, 0.0]}, "positive"),
    ({"tolerance_db": 3.0, "abort_db": 2.0}, "abort_db"),
    ({"rms_limit": -1.0}, "rms_limit"),
])
def test_bad_direction_specs_name_the_field(kwargs, match):
    with pytest.raises(ValueError, match=match):
        DirectionSpec(**kwargs)


def test_control_band_must_be_ordered():
    with pytest.raises(ValueError, match="control_band_hz"):
        ControlSpec(control_band_hz=[500.0, 5.0])
