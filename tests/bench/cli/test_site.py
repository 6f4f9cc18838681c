"""``bench site`` end to end on synthetic site records (not VC curves): outputs, bad input, --verify closure."""

import json

import numpy as np
import pytest
from scipy import signal

import bench.readers.casing_stream as cs
from bench.cli.main import main
from bench.config import build, load_config
from bench.readers.casing_stream import CasingStream
from bench.readers.channel_map import read_channel_map
from bench.readers.params import ClipParams
from bench.report.site import SiteContext, measure_site
from estimator.rms_error import PhaseErrorParams, rms_phase_error
from estimator.site_assessment import SiteParams
from meter.lowpass import LowPassParams
from meter.paper_model import PaperModelParams, paper_model
from tests.bench.site.synthetic import casing_motion, volts, write_map, write_npz, write_psd_uff

FS = 4800.0


@pytest.fixture(scope="module")
def site(tmp_path_factory):
    d = tmp_path_factory.mktemp("site")
    a0 = casing_motion(int(40 * FS), FS, seed=11)
    return d, a0, write_npz(d / "rec.npz", volts(a0), FS), write_map(d / "map.toml")


def _run(args, capsys):
    status = main(["site", *map(str, args)])
    out = capsys.readouterr()
    return status, out.out, out.err


def test_site_outputs_and_the_eq29_of_the_true_casing_motion(site, tmp_path, capsys):
    d, a0, rec, cmap = site
    out = tmp_path / "out"
    status, text, err = _run([rec, "--map", cmap, "--out", out, "--limit-g-h", "100", "--response-time-s", "0.1",
                              "--full-scale-g-h", "3.6e6"], capsys)
    assert status == 0, err
    for name in ("site.json", "report.md", "budget.png", "vc_class.png", "tradeoff.png"):
        assert (out / name).stat().st_size > 500
    a = json.loads((out / "site.json").read_text())
    # independent: scipy's csd of the true a0 (what the channel map and the Welch stream must recover)
    cfg = load_config(None)
    site_p = build(SiteParams, cfg["site"]["analysis"])
    seg = site_p.segment_samples(FS)
    f, _ = signal.csd(a0[0], a0[0], fs=FS, window=signal.windows.hann(seg, sym=True), nperseg=seg,
                      noverlap=seg // 2, nfft=int(2 ** np.ceil(np.log2(seg))), detrend=False)
    keep = (f >= site_p.f_min_hz) & (f <= site_p.f_max_hz)
    phi = np.empty((6, 6, keep.sum()), dtype=complex)
    for i in range(6):
        for j in range(6):
            phi[i, j] = signal.csd(a0[j], a0[i], fs=FS, window=signal.windows.hann(seg, sym=True), nperseg=seg,
                                   noverlap=seg // 2, nfft=int(2 ** np.ceil(np.log2(seg))), detrend=False)[1][keep]
    ref = rms_phase_error(paper_model(PaperModelParams()), f[keep], phi, PhaseErrorParams(), LowPassParams())
    assert a["rms_phase_error_rad"] == pytest.approx(ref.sigma_rad, rel=1e-6)
    assert a["rms_flow_error_g_per_h"] == pytest.approx(a["rms_flow_error_kg_s"] * 3.6e6, rel=1e-12)
    assert a["rms_flow_error_percent_of_full_scale"] == pytest.approx(100 * a["rms_flow_error_g_per_h"] / 3.6e6)
    assert a["pass"] is (a["rms_flow_error_g_per_h"] <= 100)
    assert a["rms_phase_error_diagonal_only_rad"] != pytest.approx(a["rms_phase_error_rad"], rel=1e-3)
    assert a["best_filter"]["rise_time_10_90_s"] <= 0.1
    assert len(a["lowpass_tradeoff"]) == 20 and a["vc_class"]["per_band"]
    assert "rms phase error" in text and "PASS" in text or "FAIL" in text


def test_site_result_does_not_depend_on_the_read_chunk(site, monkeypatch):
    _, _, rec, cmap = site
    cfg = load_config(None)
    ctx = SiteContext.from_config(cfg)
    sigmas = []
    for chunk in (240, 1000, 24000):
        monkeypatch.setattr(cs, "CHUNK_SAMPLES", chunk)
        stream = CasingStream([rec], read_channel_map(cmap), ClipParams(), ctx.site.min_record_s, ctx.site.f_max_hz)
        spec = measure_site(stream, ctx)
        sigmas.append(rms_phase_error(ctx.model, spec.f_hz, spec.phi, ctx.phase, ctx.lowpass).sigma_rad)
    assert sigmas[1] == pytest.approx(sigmas[0], rel=1e-12) and sigmas[2] == pytest.approx(sigmas[0], rel=1e-12)


def test_error_over_time_windows(site, tmp_path, capsys):
    _, _, rec, cmap = site
    cfg = tmp_path / "c.toml"
    cfg.write_text("[site.analysis]\nwindow_s = 10.0\nwindows_from_s = 30.0\n")
    assert _run([rec, "--map", cmap, "--out", tmp_path / "o", "--config", cfg, "--limit-g-h", "3.5"], capsys)[0] == 0
    a = json.loads((tmp_path / "o" / "site.json").read_text())
    t = a["over_time"]
    # pass needs the whole record and the 95th percentile of the windows within the limit
    assert a["pass_whole_record"] is (a["rms_flow_error_g_per_h"] <= 3.5)
    assert a["pass"] is (a["pass_whole_record"] and t["p95_flow_error_g_per_h"] <= 3.5)
    assert t["windows"] == 4 and t["start_s"] == [0.0, 10.0, 20.0, 30.0]
    assert t["worst_flow_error_g_per_h"] == max(t["flow_error_g_per_h"])
    # a stationary record: each window near the whole record's error
    assert np.allclose(t["flow_error_g_per_h"], a["rms_flow_error_g_per_h"], rtol=0.25)
    assert (tmp_path / "o" / "over_time.png").exists()


def test_vc_input_equals_model_error(tmp_path, capsys):
    assert _run(["--vc", "VC-C", "--out", tmp_path / "o"], capsys)[0] == 0
    a = json.loads((tmp_path / "o" / "site.json").read_text())
    assert main(["model", "error", "--vc", "VC-C", "--json"]) == 0
    ref = json.loads(capsys.readouterr().out)
    assert a["rms_phase_error_rad"] == pytest.approx(ref["rms_phase_error_rad"], rel=1e-12)


def _bad(tmp_path, name, v, fs=FS, channels=None, units=None):
    p = tmp_path / name
    n = v.shape[0]
    kw = {"data": np.ascontiguousarray(v.T), "channels": np.array(channels or [f"ai{i}" for i in range(n)])}
    if fs is not None:
        kw["fs_hz"] = fs
    if units is not None:
        kw["units"] = np.array(units)
    np.savez(p, **kw)
    return p


def test_bad_input_one_line_exit_2_nothing_written(site, tmp_path, capsys):
    _, a0, _, cmap = site
    v = volts(a0[:, : int(20 * FS)])
    nan = v.copy()
    nan[2, 777] = np.inf
    clip = v.copy()
    clip[6] = np.clip(clip[6], None, np.percentile(clip[6], 98))
    cases = [
        (_bad(tmp_path, "nan.npz", nan), "nan.npz: channel 'ai2': sample 777 is inf"),
        (_bad(tmp_path, "clip.npz", clip), "clip.npz: channel 'ai6': clipped"),
        (_bad(tmp_path, "miss.npz", v[:7]), "channel(s) ['ai7'] of the map map.toml are missing"),
        (_bad(tmp_path, "norate.npz", v, fs=None), "norate.npz: missing sample rate"),
        (_bad(tmp_path, "rate.npz", v, fs=1500.0), "rate.npz: wrong sample rate: 1500 Hz puts Nyquist"),
        (_bad(tmp_path, "short.npz", v[:, :20000]), "short.npz: record too short: 4.17 s"),
        (_bad(tmp_path, "unit.npz", v, units=["V"] * 7 + ["m/s^2"]),
         "unit.npz: channel 'ai7': unit mismatch: the file says 'm/s^2'"),
    ]
    for path, message in cases:
        out = tmp_path / f"out-{path.stem}"
        status, _, err = _run([path, "--map", cmap, "--out", out], capsys)
        assert status == 2, (path, err)
        assert err.startswith("bench: error: ") and err.count("\n") == 1 and message in err, err
        assert not out.exists()
        assert not list(tmp_path.glob(f".out-{path.stem}.tmp-*"))


def test_usage_errors(site, tmp_path, capsys):
    _, _, rec, cmap = site
    for args in ([rec], ["--vc", "VC-C", "--psd", cmap], ["--vc", "VC-C", "--verify"], [rec, "--map", cmap,
                                                                                          "--limit-g-h", "-1"]):
        status, _, err = _run([*args, "--out", tmp_path / "o"], capsys)
        assert status == 2 and err.count("\n") == 1, err
    assert not (tmp_path / "o").exists()


def test_verify_closure_within_5_percent(tmp_path, capsys):
    """Eq. 29 with the measured cross-spectrum against the virtual instrument driven by the same record.

    The instrument is built on the nominal model here (as-built = nominal, no gain mismatch or crosstalk),
    so the comparison checks the prediction chain (readers, channel map, Welch, Eq. 29 vs resampling and
    the time-domain meter); the default as-built hardware differs from the nominal model on purpose.
    """
    a0 = casing_motion(int(100 * FS), FS, seed=23)
    rec = write_npz(tmp_path / "long.npz", volts(a0), FS)
    cmap = write_map(tmp_path / "map.toml")
    m = paper_model(PaperModelParams())
    cfg = tmp_path / "ideal.toml"
    cfg.write_text("[meter.as_built]\nnatural_frequencies_hz = " + json.dumps([round(float(x), 6) for x in
                   m.frequencies_hz]) + "\nsensor_gain_mismatch = 0.0\ncrosstalk_act_m = [0.0, 0.0, 0.0, 0.0, 0.0, "
                   "0.0, 0.0, 0.0]\ncrosstalk_cor_m = [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]\n")
    status, text, err = _run([rec, "--map", cmap, "--out", tmp_path / "o", "--verify", "--config", cfg], capsys)
    assert status == 0, err
    v = json.loads((tmp_path / "o" / "site.json").read_text())["verify"]
    assert v["resampling"] == "5/1" and v["instrument_rate_hz"] == 24000.0
    assert v["background_rms_rad"] < 0.3 * v["delta_phi_rms_rad"]
    assert v["measured_over_predicted"] == pytest.approx(1.0, abs=0.05)
    assert "verify: measured rms delta-phi" in text


def test_psd_as_uff58_equals_the_csv_form(tmp_path, capsys):
    from bench.readers.psd_files import write_psd_csv

    f = np.arange(1.0, 500.0, 0.5)
    phi = np.zeros((6, f.size))
    phi[1] = 1e-7 / (1 + (f / 50) ** 2)
    phi[2] = 0.3e-7
    write_psd_csv(tmp_path / "p.csv", f, phi)
    write_psd_uff(tmp_path / "p.uff", f, phi, {1: "a_y", 2: "a_z"})
    assert _run(["--psd", tmp_path / "p.csv", "--out", tmp_path / "c"], capsys)[0] == 0
    status, text, err = _run(["--psd", tmp_path / "p.uff", "--out", tmp_path / "u"], capsys)
    assert status == 0, err
    c = json.loads((tmp_path / "c" / "site.json").read_text())
    u = json.loads((tmp_path / "u" / "site.json").read_text())
    assert u["rms_phase_error_rad"] == pytest.approx(c["rms_phase_error_rad"], rel=1e-9)
    assert "assumption: a_x = 0 (not in the PSD file)" in u["notes"]


def test_one_dof_reduction_beside_the_full_model(site, tmp_path, capsys):
    """The paper's 1-D reduction (Section 5.1) in the summary, site.json and report.md: the reduction fed with
    the measured cross-spectrum moved to its origin, with its error relative to the full model."""
    from estimator.one_dof_error import one_dof_comparison

    _, _, rec, cmap = site
    out = tmp_path / "o"
    status, text, err = _run([rec, "--map", cmap, "--out", out], capsys)
    assert status == 0, err
    a = json.loads((out / "site.json").read_text())
    d = a["one_dof"]
    ctx = SiteContext.from_config(load_config(None))
    stream = CasingStream([rec], read_channel_map(cmap), ClipParams(), ctx.site.min_record_s, ctx.site.f_max_hz)
    spec = measure_site(stream, ctx)
    ref = one_dof_comparison(ctx.model, spec.f_hz, spec.phi, ctx.phase, ctx.lowpass, flow_kg_s=ctx.flow_kg_s)
    assert d["rms_phase_error_rad"] == pytest.approx(ref.reduced.sigma_rad, rel=1e-9)
    assert d["rms_flow_error_g_per_h"] == pytest.approx(ref.reduced.flow_error_kg_s * 3.6e6, rel=1e-9)
    assert d["relative_error"] == pytest.approx(d["rms_phase_error_rad"] / a["rms_phase_error_rad"] - 1, rel=1e-9)
    assert d["modal_mass_kg"] == pytest.approx(ref.reduction.mass_kg)
    # the site's rotations reach the full model; the reduction sees a_y at its origin only
    assert d["relative_error"] != pytest.approx(0.0, abs=1e-3)
    assert f"1-D reduction (Section 5.1): rms phase error {d['rms_phase_error_rad']:.4g} rad" in text
    assert f"{d['relative_error']:+.1%} relative to the full model" in text
    report = (out / "report.md").read_text()
    assert "## The paper's 1-D reduction beside the full model (Section 5.1)" in report
    assert f"| 1-D reduction | {d['rms_phase_error_rad']:.4e} |" in report


def test_one_dof_on_vc_c_equals_bench_compare(tmp_path, capsys):
    assert _run(["--vc", "VC-C", "--out", tmp_path / "o"], capsys)[0] == 0
    a = json.loads((tmp_path / "o" / "site.json").read_text())
    (tmp_path / "d.toml").write_text("")
    (tmp_path / "f.toml").write_text('[model]\nname = "fem"\n')
    assert main(["compare", str(tmp_path / "d.toml"), str(tmp_path / "f.toml"), "--vc", "VC-C", "--out",
                 str(tmp_path / "c")]) == 0
    capsys.readouterr()
    row = json.loads((tmp_path / "c" / "compare.json").read_text())["designs"][0]["nominal"]["disturbances"][0]
    assert a["one_dof"]["rms_phase_error_rad"] == pytest.approx(row["one_dof_rms_phase_error_rad"], rel=1e-9)
    assert a["one_dof"]["relative_error"] == pytest.approx(row["one_dof_relative_error"], rel=1e-9)
    assert a["rms_flow_error_g_per_h"] == pytest.approx(row["rms_flow_error_g_per_h"], rel=1e-9)
