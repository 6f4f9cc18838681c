"""``bench model figures`` and ``bench model error`` end to end on the paper model."""

import csv
import json

import numpy as np
import pytest

from bench.cli.main import main
from bench.readers.psd_files import write_psd_csv


def test_model_figures_write_png_and_csv(tmp_path):
    assert main(["model", "figures", "--out", str(tmp_path), "--model", "paper"]) == 0
    for stem in ("fig5_transmissibility", "fig6_phase_transmissibility", "fig11b_origin_shift"):
        assert (tmp_path / f"{stem}.png").stat().st_size > 10_000
        with (tmp_path / f"{stem}.csv").open() as fh:
            rows = list(csv.reader(fh))
        assert len(rows) > 10 and all(len(r) == len(rows[0]) for r in rows)
    with (tmp_path / "fig11b_origin_shift.csv").open() as fh:
        data = list(csv.DictReader(fh))
    f = np.array([float(r["paper_F_dis_1_alpha_Rx"]) for r in data])
    assert f[0] > 0 > f[-1]  # the sign change of Fig. 11b


def test_model_error_vc_json(capsys):
    assert main(["model", "error", "--model", "paper", "--vc", "VC-C", "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["rms_phase_error_rad"] > 0
    assert report["rms_flow_error_kg_s"] == pytest.approx(
        report["rms_phase_error_rad"] / abs(report["sensitivity_rad_s_per_kg"]), rel=1e-12)


def test_model_error_psd_file_scales_with_level(tmp_path, capsys):
    f = np.linspace(1.0, 600.0, 1200)
    phi = np.zeros((6, f.size))
    phi[1] = 1e-8
    for level, name in ((1.0, "a.csv"), (4.0, "b.csv")):
        write_psd_csv(tmp_path / name, f, level * phi)
    assert main(["model", "error", "--psd", str(tmp_path / "a.csv"), "--json"]) == 0
    a = json.loads(capsys.readouterr().out)["rms_phase_error_rad"]
    assert main(["model", "error", "--psd", str(tmp_path / "b.csv"), "--json"]) == 0
    b = json.loads(capsys.readouterr().out)["rms_phase_error_rad"]
    assert b == pytest.approx(2.0 * a, rel=1e-9)  # sigma scales with the square root of the PSD


def test_model_error_bad_vc_name_exit_2(capsys):
    assert main(["model", "error", "--vc", "VC-Q"]) == 2
    err = capsys.readouterr().err
    assert "VC-Q" in err and err.count("\n") == 1
