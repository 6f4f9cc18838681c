"""The virtual meter as a whole (tube + sensors + drive + demodulator), and the as-built model."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from bench.config import ConfigError, build
from meter.as_built import AsBuiltParams, SensorNoise, SensorNoiseParams, as_built_model
from meter.demodulator import DemodulatorParams
from meter.drive import DriveParams, actuation_resonance
from dsp_kernels.demodulation import phase_angle
from dsp_kernels.instrument import meter_segment
from meter.instrument import MeterInstrument
from meter.lowpass import LowPassParams
from meter.paper_data import TABLE1_EXPERIMENT_HZ

FS_HZ = 24000.0
#: Test flow: 10 paper flow units (10 g/h in the default reading of Eq. 11), Delta phi ~ 7 mrad.
FLOW_UNITS = 10.0


@pytest.fixture(scope="module")
def flow(cfg):
    return FLOW_UNITS * cfg["model"]["paper"]["flow_unit_kg_s"]


def sensitivity(model, f_hz, d_flow=1e-9):
    """S = d(arg s1 - arg s2)/d mdot (Eq. 20) from the steady-state harmonic response of Eq. 8 at f_hz."""

    def dphi(flow):
        A, B, C, _ = model.state_space(flow)
        h = C @ np.linalg.solve(2j * np.pi * f_hz * np.eye(A.shape[0]) - A, B[:, 0])
        return np.angle(h[0] * np.conj(-h[1]))  # arg s1 - arg s2 + pi, wrapped

    return (dphi(d_flow) - dphi(-d_flow)) / (2 * d_flow)


@pytest.fixture(scope="module")
def parts(cfg):
    m = cfg["meter"]
    return dict(
        drive=build(DriveParams, m["drive"], "meter.drive"),
        lowpass=build(LowPassParams, m["lowpass"], "meter.lowpass"),
        demodulator=build(DemodulatorParams, m["demodulator"], "meter.demodulator"),
        sensors=build(SensorNoiseParams, m["sensors"], "meter.sensors"),
    )


def make(as_built, parts, flow, noise=True, design=None, **changes):
    """The instrument; by default started on its own steady state (the demodulator tests), with
    ``startup="sweep"`` and a ``design`` model as the bench runs it."""
    p = dict(parts)
    if not noise:
        p["sensors"] = replace(p["sensors"], noise_asd_m_per_rthz=0.0)
    p["drive"] = replace(p["drive"], **{"startup": "steady_state", "settle_time_s": 1.0, **changes})
    s = sensitivity(as_built, actuation_resonance(as_built).frequency_hz)
    return MeterInstrument(as_built, fs_hz=FS_HZ, sensitivity_rad_s_per_kg=s, flow_kg_s=flow, design_model=design,
                           **p)


def run(inst, a0, block):
    out = [inst.process(a0[:, k : k + block]) for k in range(0, a0.shape[1], block)]
    return {
        f: np.concatenate([getattr(b, f) for b in out]) for f in ("delta_phi", "flow", "s1", "output_index")
    }


# ---------------------------------------------------------------------------------------------- as built
def test_as_built_model_rows(nominal, cfg):
    p = build(AsBuiltParams, cfg["meter"]["as_built"], "meter.as_built")
    m = as_built_model(nominal, p)
    np.testing.assert_array_equal(m.frequencies_hz, TABLE1_EXPERIMENT_HZ)
    eps = p.sensor_gain_mismatch
    # y_act sees eps/2 of the Coriolis row plus the in-plane crosstalk; y_cor eps/2 of the actuation row.
    np.testing.assert_allclose(
        m.y_act_row,
        nominal.y_act_row + p.crosstalk_act_m + 0.5 * eps * (nominal.y_cor_row + p.crosstalk_cor_m),
    )
    np.testing.assert_allclose(
        m.y_cor_row,
        nominal.y_cor_row + p.crosstalk_cor_m + 0.5 * eps * (nominal.y_act_row + p.crosstalk_act_m),
    )
    for k in (0, 1, 3):  # Fig. 9: y_act shows 42 Hz, 61 Hz (in-plane) and 183 Hz
        assert m.y_act_row[k] != 0 and nominal.y_act_row[k] == 0
    np.testing.assert_array_equal(m.c_red_per_kg_s, nominal.c_red_per_kg_s)
    np.testing.assert_array_equal(m.b_act, nominal.b_act)
    with pytest.raises(ConfigError, match="damping_ratios"):
        build(AsBuiltParams, {**cfg["meter"]["as_built"], "damping_ratios": [0.002] * 7}, "meter.as_built")


def test_every_run_seed_draws_its_own_sensor_noise(cfg):
    p = build(SensorNoiseParams, cfg["meter"]["sensors"], "meter.sensors")
    a, b = (SensorNoise(p, FS_HZ, run_seed=k).process(np.zeros((2, 24000))) for k in (1, 2))
    again = SensorNoise(p, FS_HZ, run_seed=1).process(np.zeros((2, 24000)))
    np.testing.assert_array_equal(a, again)
    # Independent realisations: the correlation of 24000 samples scatters by 1/sqrt(24000) = 0.006.
    assert abs(np.corrcoef(a[0], b[0])[0, 1]) < 0.03
    other_config_seed = SensorNoise(replace(p, seed=p.seed + 1), FS_HZ, run_seed=1).process(np.zeros((2, 24000)))
    assert abs(np.corrcoef(a[0], other_config_seed[0])[0, 1]) < 0.03
    with pytest.raises(ValueError, match="run_seed"):
        SensorNoise(p, FS_HZ, run_seed=-1)


def test_sensor_noise_rms_and_block_invariance(cfg):
    p = build(SensorNoiseParams, cfg["meter"]["sensors"], "meter.sensors")
    whole = SensorNoise(p, FS_HZ).process(np.zeros((2, 48000)))
    noise = SensorNoise(p, FS_HZ)
    split = np.hstack([noise.process(np.zeros((2, n))) for n in (1, 239, 24000, 23760)])
    np.testing.assert_array_equal(split, whole)
    rms = p.noise_asd_m_per_rthz * np.sqrt(FS_HZ / 2)
    # 48000 Gaussian samples per sensor: the RMS estimate has a relative std of 1/sqrt(2 * 48000) = 0.3 %.
    np.testing.assert_allclose(np.std(whole, axis=1), rms, rtol=0.015)
    assert abs(np.corrcoef(whole)[0, 1]) < 0.015
    with pytest.raises(ValueError, match="NaN"):
        noise.process(np.full((2, 3), np.nan))


# ---------------------------------------------------------------------------------------------- instrument
def test_constant_flow_gives_s_times_flow(as_built, parts, flow):
    inst = make(as_built, parts, flow, noise=False)
    out = run(inst, np.zeros((6, 2 * 24000)), 24000)
    late = out["output_index"] >= 24000
    expected = sensitivity(as_built, actuation_resonance(as_built).frequency_hz) * flow
    assert inst.sensitivity_rad_s_per_kg * flow == expected
    assert abs(expected) > 5e-3  # a measurable Delta phi
    # Small-angle and harmonic-response effects are O(Delta phi^2) ~ 1e-5 relative; 2 f ripple averages out.
    assert np.mean(out["delta_phi"][late]) == pytest.approx(expected, rel=1e-3)
    assert np.mean(out["flow"][late]) == pytest.approx(flow, rel=1e-3)


def test_zero_flow_gives_zero_phase(as_built, parts):
    inst = make(as_built, parts, 0.0, noise=False)
    out = run(inst, np.zeros((6, 24000)), 24000)
    # Gain mismatch and crosstalk do not bias Delta phi: atan2 is scale-free and the in-plane modes are
    # not driven.
    assert np.max(np.abs(out["delta_phi"][out["output_index"] >= 12000])) < 1e-9


def test_drive_locks_to_the_as_built_actuation_mode(as_built, parts, flow):
    inst = make(as_built, parts, flow)
    a0 = np.zeros((6, 2 * 24000))
    blocks = [inst.process(a0[:, k : k + 4800]) for k in range(0, a0.shape[1], 4800)]
    status = inst.status
    # Table 1's 88.3 Hz up to the ZOH half-sample delay (~2 mHz, see test_drive).
    assert status.drive_frequency_hz == pytest.approx(TABLE1_EXPERIMENT_HZ[2], abs=5e-3)
    assert status.locked and status.settled
    # |y_act| from the measured signals over the last 0.1 s: fit b sin + a cos with the reference phase.
    last = blocks[-1]
    theta, y = last.reference_phase[-2400:], last.y_act[-2400:]
    coef, *_ = np.linalg.lstsq(np.column_stack([np.sin(theta), np.cos(theta)]), y, rcond=None)
    # Sensor noise (0.16 um RMS) over 2400 samples leaves ~5e-3 um on the fitted amplitude.
    assert np.hypot(*coef) == pytest.approx(parts["drive"].amplitude_m, rel=5e-3)
    assert abs(np.arctan2(coef[1], coef[0])) < 0.01  # y_act lags the moment by 90 degrees


def test_block_size_invariance(as_built, parts, flow):
    rng = np.random.default_rng(5)
    a0 = 0.01 * rng.standard_normal((6, 24000))
    ref = run(make(as_built, parts, flow), a0, 24000)
    scale = np.max(np.abs(ref["delta_phi"]))
    for block in (240, 1000):
        out = run(make(as_built, parts, flow), a0, block)
        assert np.max(np.abs(out["delta_phi"] - ref["delta_phi"])) < 1e-9 * scale, block
    inst = make(as_built, parts, flow)
    cuts = [0, 1, 239, 480, 481, 5000, 5001, 17000, 24000]
    out = [inst.process(a0[:, a:b]) for a, b in zip(cuts[:-1], cuts[1:], strict=True)]
    dphi = np.concatenate([b.delta_phi for b in out])
    assert np.max(np.abs(dphi - ref["delta_phi"])) < 1e-9 * scale
    assert [b.start_sample for b in out] == cuts[:-1]


def _period_by_period(inst: MeterInstrument, a0: np.ndarray) -> dict:
    """The instrument's samples through its kernel one control period at a time, with the drive's own
    Python steps (:meth:`Drive.advance`, recording the start-up) between the periods."""
    n = a0.shape[1]
    s, moment, freq, theta, phasor = np.empty((2, n)), np.empty(n), np.empty(n), np.empty(n), np.empty((2, n))
    modes, casing, q = inst._sim.kernel_arrays()
    w = np.ascontiguousarray(a0.T @ casing)
    drive, noise, demod = inst.drive, inst._noise, inst._demod
    pos = 0
    while pos < n:
        offset, length, amplitude, phase0, step = drive.next_segment_parameters(n - pos)
        meter_segment(w, 0, pos, length, offset, amplitude, phase0, step, drive.frequency_hz, modes, q,
                      noise.stream_state, noise.rms_m, demod.lowpass_sos, demod.lowpass_state, drive.fit_sums, s,
                      moment, freq, theta, phasor)
        sl = slice(pos, pos + length)
        drive.advance(length, moment[sl], 0.5 * (s[0, sl] - s[1, sl]))
        pos += length
    delta_phi = np.empty(n)
    phase_angle(phasor[0], phasor[1], delta_phi)  # numpy's arctan2 within 1 ulp (tests/dsp_kernels)
    return dict(s1=s[0], s2=s[1], drive_moment=moment, drive_frequency_hz=freq, reference_phase=theta,
                delta_phi=delta_phi)


@pytest.mark.parametrize("startup, n", [("steady_state", 29000), ("sweep", 10 * 24000 + 500)])
def test_the_block_kernel_steps_the_drive_as_the_drive_itself(nominal, as_built, parts, flow, startup, n):
    """A block is one compiled call with the drive's period steps inside (:func:`dsp_kernels.instrument.
    meter_block`; the sweep's record fitted between two calls); period by period with the drive's own
    steps, the same samples give the same numbers to the bit, and the same drive status."""
    rng = np.random.default_rng(12)
    a0 = 0.01 * rng.standard_normal((6, n))  # whole periods and part of the next
    ref_inst, inst = (make(as_built, parts, flow, design=nominal, startup=startup) for _ in range(2))
    ref = _period_by_period(ref_inst, a0)
    got = inst.process(a0)
    for key, value in ref.items():
        np.testing.assert_array_equal(getattr(got, key), value, err_msg=key)
    assert inst.drive.status == ref_inst.drive.status
    assert inst.drive.sample_index == ref_inst.drive.sample_index == n
    assert inst.drive.status.sample_index == n - n % 1200
    assert inst.drive.measured_plant == ref_inst.drive.measured_plant
    assert (inst.drive.measured_plant is None) == (startup != "sweep")
    np.testing.assert_array_equal(inst.drive.fit_sums, ref_inst.drive.fit_sums)


def test_flow_step_between_blocks(as_built, parts, flow):
    inst = make(as_built, parts, 0.0, noise=False)
    inst.process(np.zeros((6, 12000)))
    inst.set_flow(flow)
    assert inst.flow_kg_s == flow
    out = run(inst, np.zeros((6, 36000)), 12000)
    late = out["output_index"] >= 36000
    assert np.mean(out["flow"][late]) == pytest.approx(flow, rel=1e-3)


def test_settled_flag(as_built, parts):
    inst = make(as_built, parts, 0.0, noise=False, settle_time_s=0.5)
    block = inst.process(np.zeros((6, 24000)))
    np.testing.assert_array_equal(block.settled, block.output_index >= 12000)


def test_bad_input_raises(as_built, parts):
    inst = make(as_built, parts, 0.0)
    a0 = np.zeros((6, 100))
    a0[2, 50] = np.nan
    with pytest.raises(ValueError, match="NaN"):
        inst.process(a0)
    with pytest.raises(ValueError, match="shape"):
        inst.process(np.zeros((7, 100)))
    with pytest.raises(ValueError, match="flow"):
        inst.set_flow(float("inf"))


# ---------------------------------------------------------------------------------------------- start-up
@pytest.mark.parametrize("f3_hz", [80.5, TABLE1_EXPERIMENT_HZ[2], 90.0, 94.0])
def test_sweep_startup_finds_the_built_resonance_from_the_signals(nominal, cfg, parts, f3_hz):
    """Designed from the nominal model (87.0 Hz), the drive measures a tube it was not told about."""
    ab = build(AsBuiltParams, cfg["meter"]["as_built"], "meter.as_built")
    freqs = ab.natural_frequencies_hz.copy()
    freqs[2] = f3_hz
    tube = as_built_model(nominal, replace(ab, natural_frequencies_hz=freqs))
    inst = make(tube, parts, 0.0, design=nominal, startup="sweep")
    assert inst.drive.measured_plant is None
    rng = np.random.default_rng(3)
    a0 = 0.02 * rng.standard_normal((6, 24000))  # a shaking casing during the start-up
    seconds = 14
    for _ in range(seconds):
        inst.process(a0)
    truth = actuation_resonance(tube, fs_hz=FS_HZ)  # for the check only
    got = inst.drive.measured_plant
    # 8 s record, 0.125 Hz lines, one-mode fit: the 90-degree point within a few mHz, |H| and sigma ~1 %.
    assert got.frequency_hz == pytest.approx(truth.frequency_hz, abs=5e-3)
    assert got.gain_m_per_n_m == pytest.approx(truth.gain_m_per_n_m, rel=0.02)
    assert got.decay_rate_s == pytest.approx(truth.decay_rate_s, rel=0.03)
    assert got.polarity == truth.polarity
    status = inst.status
    assert status.locked and status.settled
    assert status.drive_frequency_hz == pytest.approx(truth.frequency_hz, abs=5e-3)
    assert status.amplitude_m == pytest.approx(parts["drive"].amplitude_m, rel=0.01)
    p = inst.drive.params
    assert inst.valid_from_sample == inst.drive.startup_samples + round(p.settle_time_s * FS_HZ)
    assert inst.drive.startup_samples == round((p.sweep_time_s + p.ring_time_s) * FS_HZ)


def test_sweep_startup_is_block_size_invariant(nominal, as_built, parts):
    rng = np.random.default_rng(9)
    a0 = 0.01 * rng.standard_normal((6, 24000 * 10))
    # (7777: the start-up ends inside a block, and the rest of it runs in the block kernel)
    outs = [run(make(as_built, parts, 0.0, design=nominal, startup="sweep"), a0, block)["delta_phi"]
            for block in (24000, 1000, 240, 7777)]
    for out in outs[1:]:
        assert np.max(np.abs(out - outs[0])) < 1e-9 * np.max(np.abs(outs[0]))


def test_sweep_startup_names_a_resonance_outside_its_search_range(nominal, cfg, parts):
    ab = build(AsBuiltParams, cfg["meter"]["as_built"], "meter.as_built")
    freqs = ab.natural_frequencies_hz.copy()
    freqs[2] = 100.0  # the search range is 87.0 Hz (1 +- 0.1)
    inst = make(as_built_model(nominal, replace(ab, natural_frequencies_hz=freqs)), parts, 0.0, design=nominal,
                startup="sweep")
    with pytest.raises(RuntimeError, match="search range"):
        for _ in range(9):
            inst.process(np.zeros((6, 24000)))
