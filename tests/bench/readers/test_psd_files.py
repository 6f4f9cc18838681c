"""Six-direction PSD CSV files."""

import numpy as np
import pytest

from bench.readers.psd_files import COLUMNS, PsdFileError, read_psd_csv, write_psd_csv

HEADER = ",".join(COLUMNS)


def _write(tmp_path, text):
    p = tmp_path / "psd.csv"
    p.write_text(text, encoding="utf-8")
    return p


def test_round_trip(tmp_path):
    f = np.array([1.0, 1.5, 2.0, 10.0])
    phi = np.abs(np.random.default_rng(1).normal(size=(6, 4))) * 1e-7
    p = tmp_path / "x.csv"
    write_psd_csv(p, f, phi, comments=["experiment 4"])
    got = read_psd_csv(p)
    np.testing.assert_array_equal(got.f_hz, f)
    np.testing.assert_array_equal(got.phi, phi)
    assert "experiment 4" in got.comments
    assert p.read_text().splitlines()[0].startswith("# one-sided PSD")


def test_columns_in_any_order(tmp_path):
    cols = list(COLUMNS)[::-1]
    rows = "\n".join(",".join(str(v) for v in row) for row in [[6, 5, 4, 3, 2, 1, 1.0], [6, 5, 4, 3, 2, 1, 2.0]])
    got = read_psd_csv(_write(tmp_path, ",".join(cols) + "\n" + rows + "\n"))
    np.testing.assert_array_equal(got.f_hz, [1.0, 2.0])
    np.testing.assert_array_equal(got.phi[:, 0], [1, 2, 3, 4, 5, 6])


@pytest.mark.parametrize(
    "body, message",
    [
        ("1,0,0,0,0,0,0\n2,0,0,x,0,0,0\n", r":4: column 'a_z': 'x' is not a number"),
        ("1,0,0,0,0,0,0\n2,0,-1e-9,0,0,0,0\n", r":4: column 'a_y': -1e-09 is negative"),
        ("1,0,0,0,0,0,0\n2,0,0,0,nan,0,0\n", r":4: column 'alpha_Rx': 'nan' is not finite"),
        ("2,0,0,0,0,0,0\n2,0,0,0,0,0,0\n", r":4: column 'f_hz': 2.0 does not increase"),
        ("1,0,0,0,0,0,0\n2,0,0,0,0,0\n", r":4: expected 7 fields, got 6"),
        ("1,0,0,0,0,0,0\n", r"at least two data rows"),
    ],
)
def test_bad_rows(tmp_path, body, message):
    with pytest.raises(PsdFileError, match=message):
        read_psd_csv(_write(tmp_path, "# units\n" + HEADER + "\n" + body))


def test_bad_header(tmp_path):
    with pytest.raises(PsdFileError, match=r"missing column\(s\) \['alpha_Rz'\]"):
        read_psd_csv(_write(tmp_path, "f_hz,a_x,a_y,a_z,alpha_Rx,alpha_Ry\n1,0,0,0,0,0\n"))
    with pytest.raises(PsdFileError, match=r"unknown column\(s\) \['a_w'\]"):
        read_psd_csv(_write(tmp_path, HEADER + ",a_w\n"))
    with pytest.raises(PsdFileError, match="no header"):
        read_psd_csv(_write(tmp_path, "# only a comment\n"))
    with pytest.raises(PsdFileError, match="does not exist"):
        read_psd_csv(tmp_path / "missing.csv")


def test_write_rejects_bad_arrays(tmp_path):
    with pytest.raises(ValueError, match="non-negative"):
        write_psd_csv(tmp_path / "y.csv", [1.0, 2.0], -np.ones((6, 2)))
    with pytest.raises(ValueError, match="increasing"):
        write_psd_csv(tmp_path / "y.csv", [2.0, 1.0], np.ones((6, 2)))
    with pytest.raises(ValueError, match="shape|need"):
        write_psd_csv(tmp_path / "y.csv", [1.0, 2.0], np.ones((5, 2)))
