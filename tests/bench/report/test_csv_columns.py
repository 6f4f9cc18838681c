"""The figures' CSV files: a header row, then one row per sample, columns side by side."""

import csv

import numpy as np
import pytest

from bench.report.csv_columns import write_csv


def test_columns_round_trip_with_their_header(tmp_path):
    f = np.array([1.0, 10.0, 100.0])
    g = np.array([1 / 3, 2e-9, -4.5])
    path = write_csv(tmp_path / "x.csv", ["f_hz", "g"], [f, g])
    rows = list(csv.reader(path.open()))
    assert rows[0] == ["f_hz", "g"] and len(rows) == 4
    back = np.array(rows[1:], dtype=float)
    np.testing.assert_allclose(back, np.column_stack([f, g]), rtol=1e-9, atol=0)  # 10 significant digits


def test_columns_of_unequal_length_are_refused(tmp_path):
    with pytest.raises(ValueError):
        write_csv(tmp_path / "y.csv", ["a", "b"], [np.zeros(3), np.zeros(2)])
