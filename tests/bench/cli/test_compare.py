"""``bench compare`` end to end: paper vs FEM against the model commands, design differences, --optimise,
and bad input (one line, exit 2, nothing written)."""

import json

import numpy as np
import pytest

from bench.cli.main import main
from bench.readers.psd_files import write_psd_csv
from estimator.design_metrics import step_response_time_s
from meter.lowpass import LowPassParams
from tests.bench.site.synthetic import casing_motion, volts, write_map, write_npz, write_psd_uff, write_tdms


def _toml(path, text):
    path.write_text(text, encoding="utf-8")
    return str(path)


@pytest.fixture
def designs(tmp_path):
    return (_toml(tmp_path / "paper.toml", '[model]\nname = "paper"\n'),
            _toml(tmp_path / "fem.toml", '[model]\nname = "fem"\n'))


def _json_of(capsys, argv):
    assert main(argv) == 0
    return json.loads(capsys.readouterr().out)


def test_paper_vs_fem_on_vc_c_matches_model_commands(tmp_path, designs, capsys):
    out = tmp_path / "out"
    assert main(["compare", *designs, "--vc", "VC-C", "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "vc:VC-C: lowest flow error: paper" in printed
    data = json.loads((out / "compare.json").read_text())
    assert [d["design"] for d in data["designs"]] == ["paper", "fem"]
    for d in data["designs"]:
        name = d["nominal"]["model"]
        modes = _json_of(capsys, ["model", "modes", "--model", name, "--json"])["modes"]
        got = d["nominal"]["modes"]
        assert [m["type"] for m in got] == [m["type"] for m in modes]
        np.testing.assert_allclose([m["frequency_hz"] for m in got], [m["frequency_hz"] for m in modes], atol=5e-5)
        err = _json_of(capsys, ["model", "error", "--model", name, "--vc", "VC-C", "--json"])
        row = d["nominal"]["disturbances"][0]
        assert d["nominal"]["sensitivity_rad_s_per_kg"] == pytest.approx(err["sensitivity_rad_s_per_kg"], rel=1e-12)
        assert row["rms_phase_error_rad"] == pytest.approx(err["rms_phase_error_rad"], rel=1e-12)
        assert row["rms_flow_error_g_per_h"] == pytest.approx(err["rms_flow_error_g_per_h"], rel=1e-12)
        assert abs(row["one_dof_relative_error"]) < 0.1
    assert data["decision"][0]["best_design"] == "paper"
    report = (out / "report.md").read_text()
    assert "The flow error decides, not the phase error" in report and "1-D" in report
    assert (out / "transmissibility.png").stat().st_size > 20_000


def test_designs_differing_in_filter_as_built_and_geometry(tmp_path, capsys):
    base = _toml(tmp_path / "base.toml", '[model]\nname = "fem"\n')
    other = _toml(tmp_path / "other.toml", '[model]\nname = "fem"\n[fem.geometry]\nheight_m = 0.018\n'
                  '[meter.lowpass]\norder = 2\ncutoff_hz = 3.0\n[meter.as_built]\nsensor_gain_mismatch = 0.05\n')
    psd = tmp_path / "site.csv"
    f = np.linspace(1.0, 700.0, 1400)
    phi = np.zeros((6, f.size))
    phi[1] = 1e-7 * (1 + f / 50.0)
    phi[3] = 1e-4
    write_psd_csv(psd, f, phi)
    out = tmp_path / "out"
    assert main(["compare", base, other, "--site", str(psd), "--vc", "VC-B", "--out", str(out)]) == 0
    capsys.readouterr()
    a, b = json.loads((out / "compare.json").read_text())["designs"]
    assert [r["disturbance"] for r in a["nominal"]["disturbances"]] == ["psd:site.csv", "vc:VC-B"]
    assert a["nominal"]["lowpass_response_time_10_90_s"] == pytest.approx(step_response_time_s(LowPassParams(), 24000.0))
    assert b["nominal"]["lowpass_response_time_10_90_s"] == pytest.approx(
        step_response_time_s(LowPassParams(order=2, cutoff_hz=3.0), 24000.0))
    # A taller window: lower frequencies, larger S.
    assert b["nominal"]["drive_frequency_hz"] < a["nominal"]["drive_frequency_hz"]
    assert abs(b["nominal"]["sensitivity_rad_s_per_kg"]) > abs(a["nominal"]["sensitivity_rad_s_per_kg"])
    # The site has rotations: the rotation's share shows up.
    assert a["nominal"]["disturbances"][0]["variance_share"]["alpha_Rx"] > 0


def test_optimise_small_run(tmp_path, capsys):
    """The wiring of --optimise on a few generations: the optimum is no worse than the base, the reported
    constraint state follows the slacks, the time-domain check closes on Eq. 29."""
    cfg = _toml(tmp_path / "small.toml", "[analysis.optimise]\npopulation_size = 3\nmax_generations = 2\npolish = false\n"
                "[analysis.design_check]\nduration_s = 20.0\n")
    out = tmp_path / "opt"
    assert main(["compare", cfg, "--optimise", "geometry.height_m=0.013:0.017", "--optimise",
                 "geometry.width_m=0.045:0.05", "--vc", "VC-C", "--out", str(out)]) == 0
    assert "time-domain check optimum" in capsys.readouterr().out
    data = json.loads((out / "optimise.json").read_text())
    opt, base = data["optimum"], data["base"]
    assert opt["rms_flow_error_g_per_h"] <= base["rms_flow_error_g_per_h"]
    assert opt["constraints_hold"] == all(v >= 0 for v in opt["constraint_slacks"].values())
    for label in ("base", "optimum"):
        chk = data["time_domain_check"][label]
        assert chk["drive_locked"]
        # 20 s with the 3rd-order 5 Hz low-pass: ~3.5 % standard deviation of the RMS; 4 sigma.
        assert chk["measured_over_predicted"] == pytest.approx(1.0, abs=0.15)
    assert (out / "optimum.toml").read_text().count("height_m") == 1
    assert {p.name for p in out.iterdir()} == {"optimise.json", "report.md", "optimum.toml", "transmissibility.png"}


@pytest.mark.parametrize("argv_tail,needle", [
    (["ONE", "--vc", "VC-C"], "two or more CONFIG"),
    (["ONE", "TWO"], "at least one disturbance"),
    (["ONE", "TWO", "--vc", "VC-Q"], "VC-Q"),
    (["ONE", "TWO", "--site", "REC.tdms"], "needs --map MAP.toml"),
    (["ONE", "TWO", "--site", "REC.tdms", "--map", "MAP"], "rec.tdms"),
    (["ONE", "TWO", "--site", "SHORT.npz", "--map", "MAP"], "short.npz: record too short"),
    (["ONE", "TWO", "--vc", "VC-C", "--map", "MAP"], "--map goes with recordings"),
    (["ONE", "TWO", "--site", "BAD.csv"], "BAD.csv"),
    (["ONE", "BADCFG", "--vc", "VC-C"], "nonsense"),
    (["--optimise", "geometry.height_m", "--vc", "VC-C"], "PARAM=LO:HI"),
    (["--optimise", "geometry.nope=1:2", "--vc", "VC-C"], "no such [fem] parameter"),
    (["--optimise", "geometry.height_m=0.02:0.01", "--vc", "VC-C"], "LO < HI"),
    (["--optimise", "mesh.min_arc_elements=1:5", "--vc", "VC-C"], "not a real-valued"),
    (["--optimise", "geometry.height_m=0.01:0.02", "--vc", "VC-C", "--site", "SITE.csv"], "exactly one disturbance"),
    (["ONE", "TWO", "--optimise", "geometry.height_m=0.01:0.02", "--vc", "VC-C"], "at most one CONFIG"),
])
def test_bad_input_one_line_exit_2_nothing_written(tmp_path, capsys, argv_tail, needle):
    files = {
        "ONE": _toml(tmp_path / "one.toml", '[model]\nname = "paper"\n'),
        "TWO": _toml(tmp_path / "two.toml", '[model]\nname = "fem"\n'),
        "BADCFG": _toml(tmp_path / "bad.toml", "[nonsense]\nx = 1\n"),
        "REC.tdms": _toml(tmp_path / "rec.tdms", "not a recording"),
        "BAD.csv": _toml(tmp_path / "BAD.csv", "f_hz,a_x\n1,2\n"),
        "MAP": str(write_map(tmp_path / "map.toml")),
        "SHORT.npz": str(write_npz(tmp_path / "short.npz", volts(casing_motion(4800, 4800.0)), 4800.0)),
        "SITE.csv": _toml(tmp_path / "site.csv", "f_hz,a_x,a_y,a_z,alpha_Rx,alpha_Ry,alpha_Rz\n1,0,1e-8,0,0,0,0\n"
                                                 "2,0,1e-8,0,0,0,0\n"),
    }
    out = tmp_path / "out"
    argv = ["compare", *[files.get(a, a) for a in argv_tail], "--out", str(out)]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.startswith("bench: error: ") and err.count("\n") == 1 and needle in err
    assert not out.exists()


@pytest.mark.slow
def test_optimise_two_geometry_parameters_on_vc_c(tmp_path, capsys):
    """The issue's must-show: on VC-C with two geometry parameters the optimum's flow error is lower than the
    default design's, the constraints hold, and the optimised instrument's measured RMS Delta-phi closes
    on Eq. 29 (300 s record: ~1 % standard deviation)."""
    out = tmp_path / "opt"
    assert main(["compare", "--optimise", "geometry.height_m=0.012:0.02", "--optimise",
                 "geometry.width_m=0.045:0.055", "--vc", "VC-C", "--out", str(out)]) == 0
    data = json.loads((out / "optimise.json").read_text())
    assert data["optimum"]["rms_flow_error_g_per_h"] < data["base"]["rms_flow_error_g_per_h"]
    assert data["optimum"]["constraints_hold"]
    assert all(v >= 0 for v in data["optimum"]["constraint_slacks"].values())
    chk = data["time_domain_check"]["optimum"]
    assert chk["measured_over_predicted"] == pytest.approx(1.0, abs=0.05)
    assert data["time_domain_check"]["measured_error_reduction"] > 0


def test_origin_position_moves_the_1d_height_not_a_translation_only_error(tmp_path, capsys):
    """Designs that differ only in the casing origin: a translation-only disturbance (VC curve) gives the same
    Eq. 29, and the 1-D reduction's height above the origin moves by the shift. Same file names in two
    folders get distinct labels."""
    (tmp_path / "a").mkdir()
    (tmp_path / "b").mkdir()
    a = _toml(tmp_path / "a" / "d.toml", '[model]\nname = "fem"\n')
    b = _toml(tmp_path / "b" / "d.toml", '[model]\nname = "fem"\n[fem]\norigin_m = [0.0, -0.026, -0.005]\n')
    out = tmp_path / "out"
    assert main(["compare", a, b, "--vc", "VC-B", "--out", str(out)]) == 0
    capsys.readouterr()
    da, db = json.loads((out / "compare.json").read_text())["designs"]
    assert (da["design"], db["design"]) == ("a/d", "b/d")
    ra, rb = da["nominal"]["disturbances"][0], db["nominal"]["disturbances"][0]
    assert rb["rms_phase_error_rad"] == pytest.approx(ra["rms_phase_error_rad"], rel=1e-9)
    assert db["nominal"]["one_dof"]["origin_height_m"] == pytest.approx(
        da["nominal"]["one_dof"]["origin_height_m"] + 0.005, abs=1e-9)


@pytest.mark.parametrize("fmt", ["npz", "tdms"])
def test_site_recording_gives_bench_sites_numbers(tmp_path, capsys, fmt):
    """``--site RECORD --map MAP``: bench site's reading, channel map and Welch pass, so the default design's
    phase and flow error (full cross-spectrum) and its 1-D reduction are bench site's own, to rounding."""
    fs = 4800.0
    v = volts(casing_motion(int(40 * fs), fs, seed=5))
    rec = write_npz(tmp_path / "rec.npz", v, fs) if fmt == "npz" else write_tdms(tmp_path / "rec.tdms", v, fs)
    cmap = write_map(tmp_path / "map.toml")
    assert main(["site", str(rec), "--map", str(cmap), "--out", str(tmp_path / "s")]) == 0
    site = json.loads((tmp_path / "s" / "site.json").read_text())
    default = _toml(tmp_path / "default.toml", "")
    other = _toml(tmp_path / "taller.toml", '[model]\nname = "fem"\n')
    assert main(["compare", default, other, "--site", str(rec), "--map", str(cmap), "--out", str(tmp_path / "c")]) == 0
    capsys.readouterr()
    d = json.loads((tmp_path / "c" / "compare.json").read_text())["designs"][0]
    row = d["nominal"]["disturbances"][0]
    assert row["disturbance"] == f"rec:{rec.name}"
    assert row["rms_phase_error_rad"] == pytest.approx(site["rms_phase_error_rad"], rel=1e-9)
    assert row["rms_flow_error_g_per_h"] == pytest.approx(site["rms_flow_error_g_per_h"], rel=1e-9)
    assert row["one_dof_rms_phase_error_rad"] == pytest.approx(site["one_dof"]["rms_phase_error_rad"], rel=1e-9)
    assert row["one_dof_relative_error"] == pytest.approx(site["one_dof"]["relative_error"], rel=1e-9)
    # the cross terms are in: the recording's rotations are correlated with its translations
    assert row["variance_share"]["cross"] != pytest.approx(0.0, abs=1e-3)


def test_site_recording_assumptions_and_uff_psd(tmp_path, capsys):
    """A map that measures the translations only: compare reports the assumed directions as bench site does;
    a UFF 58 PSD gives the CSV form's numbers."""
    fs = 4800.0
    rec = write_npz(tmp_path / "rec.npz", volts(casing_motion(int(20 * fs), fs, seed=9)), fs)
    cmap = write_map(tmp_path / "map.toml", measured=["a_x", "a_y", "a_z"])
    f = np.arange(1.0, 500.0, 0.5)
    phi = np.zeros((6, f.size))
    phi[1] = 1e-7 / (1 + (f / 50) ** 2)
    phi[3] = 1e-5
    write_psd_csv(tmp_path / "p.csv", f, phi)
    write_psd_uff(tmp_path / "p.uff", f, phi, {1: "a_y", 3: "alpha_Rx"})
    a, b = _toml(tmp_path / "a.toml", ""), _toml(tmp_path / "b.toml", '[model]\nname = "fem"\n')
    out = tmp_path / "c"
    assert main(["compare", a, b, "--site", str(rec), "--map", str(cmap), "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    data = json.loads((out / "compare.json").read_text())
    notes = data["disturbance_notes"]["rec:rec.npz"]
    assert any("alpha_Rx" in n for n in notes) and "note: rec:rec.npz: " in printed
    assert main(["site", str(rec), "--map", str(cmap), "--out", str(tmp_path / "s")]) == 0
    capsys.readouterr()
    assert json.loads((tmp_path / "s" / "site.json").read_text())["notes"] == notes
    assert main(["compare", a, b, "--site", str(tmp_path / "p.csv"), "--out", str(tmp_path / "pc")]) == 0
    assert main(["compare", a, b, "--site", str(tmp_path / "p.uff"), "--out", str(tmp_path / "pu")]) == 0
    capsys.readouterr()
    pc = json.loads((tmp_path / "pc" / "compare.json").read_text())["designs"]
    pu = json.loads((tmp_path / "pu" / "compare.json").read_text())["designs"]
    for x, y in zip(pc, pu, strict=True):
        assert y["nominal"]["disturbances"][0]["rms_flow_error_g_per_h"] == pytest.approx(
            x["nominal"]["disturbances"][0]["rms_flow_error_g_per_h"], rel=1e-9)
    assert any("a_x = 0" in n for n in json.loads((tmp_path / "pu" / "compare.json").read_text())[
        "disturbance_notes"]["psd:p.uff"])
