"""Classification of poles by participation and matching to nominal modes (fabricated poles)."""

from __future__ import annotations

import numpy as np
import pytest

from estimator.mode_matching import MatchingParams, NominalMode, classify, match_modes
from estimator.polymax import PolymaxPole

OUTPUTS = ("y_act", "y_cor")
INPUTS = ("a_x", "a_y", "a_z", "alpha_Rx", "alpha_Ry", "alpha_Rz")
U_RMS = np.array([1.0, 1.0, 1.0, 10.0, 10.0, 10.0])
TABLE1 = (("coriolis", 42.2), ("in-plane", 61.1), ("actuation", 88.3), ("coriolis", 183.0),
          ("in-plane", 193.0), ("in-plane", 238.0), ("actuation", 335.0), ("coriolis", 500.0))
NOMINAL = tuple(NominalMode(f"mode {k + 1}", t, f) for k, (t, f) in enumerate(TABLE1))

#: residue patterns per type (y_act, y_cor rows): where each type's modes show (Eq. 26 with crosstalk)
PATTERN = {
    "coriolis": np.array([[0, 0.0075, 0, 0, 0, 0], [0, 1.0, 0, 0.002, 0, 0]]),
    "actuation": np.array([[0, 0, 0, 0, 0, 0.01], [0, 0, 0, 0, 0, 0.0001]]),
    "in-plane": np.array([[1.0, 0, 0.01, 0, 0.001, 0.0003], [0.2, 0, 0, 0, 0, 0]]),
}


def pole(f_hz: float, kind: str, zeta: float = 0.002, unresolved: bool = False) -> PolymaxPole:
    res = PATTERN[kind].astype(complex)
    return PolymaxPole(
        frequency_hz=f_hz, damping_ratio=zeta, frequency_std_hz=1e-3, damping_std=1e-5,
        order_scatter_frequency_hz=1e-3, order_scatter_damping=1e-5,
        pole=complex(2 * np.pi * f_hz * (-zeta + 1j)), refined=True, residue=res,
        residue_std=np.full(res.shape, 1e-6), local_share=np.ones(res.shape),
        participation=np.ones(6) / np.sqrt(6), orders=(5, 6, 7), unresolved=unresolved,
    )


def as_built(scale=1.0):
    return [f * scale for _, f in TABLE1]


def test_classification_by_blocks():
    params = MatchingParams()
    for kind in PATTERN:
        c = classify(PATTERN[kind], U_RMS, OUTPUTS, INPUTS, params)
        assert c.mode_type == kind
        assert c.participation.max() == pytest.approx(1.0)
    # mode 2 with a large alpha_Rz level still counts as in-plane (it responds to a_x at any level)
    c = classify(PATTERN["in-plane"], np.array([1.0, 1, 1, 10, 10, 1e4]), OUTPUTS, INPUTS, params)
    assert c.mode_type == "in-plane" and c.scores["actuation"] == pytest.approx(1.0)
    # nothing in any block: unclassified
    only_act_ay = np.zeros((2, 6))
    only_act_ay[0, 1] = 1.0
    assert classify(only_act_ay, U_RMS, OUTPUTS, INPUTS, params).mode_type is None
    # insignificant or locally negligible entries are ignored
    noisy = PATTERN["actuation"].copy()
    noisy[1, 1] = 0.05
    assert classify(noisy, U_RMS, OUTPUTS, INPUTS, params).mode_type == "coriolis"
    std = np.full(noisy.shape, 1e-6)
    std[1, 1] = 0.05
    assert classify(noisy, U_RMS, OUTPUTS, INPUTS, params, residue_std=std).mode_type == "actuation"
    share = np.ones(noisy.shape)
    share[1, 1] = 0.05
    assert classify(noisy, U_RMS, OUTPUTS, INPUTS, params, local_share=share).mode_type == "actuation"


def test_all_matched_by_type_and_order():
    f = np.array(as_built(1.0)) * np.array([1.1, 0.9, 1.05, 0.95, 1.1, 0.9, 1.1, 0.89])
    poles = tuple(pole(fi, t) for fi, (t, _) in zip(f, TABLE1, strict=True))
    reports, classes = match_modes(poles, U_RMS, OUTPUTS, INPUTS, NOMINAL, MatchingParams())
    assert [c.mode_type for c in classes] == [t for t, _ in TABLE1]
    assert all(r.identified and r.reason == "" for r in reports)
    np.testing.assert_allclose([r.frequency_hz for r in reports], f)
    # modes 4 (coriolis) and 5 (in-plane) swapped in frequency: the types keep them apart
    f2 = f.copy()
    f2[3], f2[4] = 200.0, 180.0
    poles = tuple(pole(fi, t) for fi, (t, _) in zip(f2, TABLE1, strict=True))
    reports, _ = match_modes(poles, U_RMS, OUTPUTS, INPUTS, NOMINAL, MatchingParams())
    assert reports[3].frequency_hz == 200.0 and reports[4].frequency_hz == 180.0


def test_missing_mode_is_not_identified_and_not_replaced():
    f = as_built()
    poles = tuple(pole(fi, t) for k, (fi, (t, _)) in enumerate(zip(f, TABLE1, strict=True)) if k != 3)
    reports, _ = match_modes(poles, U_RMS, OUTPUTS, INPUTS, NOMINAL, MatchingParams())
    assert not reports[3].identified
    assert "no stable pole of type coriolis left" in reports[3].reason
    assert reports[0].frequency_hz == 42.2 and reports[7].frequency_hz == 500.0  # neighbours keep their poles
    assert all(r.identified for k, r in enumerate(reports) if k != 3)


def test_unresolved_pair_and_unclassified_poles_give_reasons():
    f = as_built()
    poles = [pole(fi, t) for fi, (t, _) in zip(f, TABLE1, strict=True)]
    poles[5] = pole(238.0, "in-plane", unresolved=True)
    poles.insert(6, pole(238.3, "in-plane", unresolved=True))
    reports, _ = match_modes(tuple(poles), U_RMS, OUTPUTS, INPUTS, NOMINAL, MatchingParams())
    assert not reports[5].identified and "two poles within the resolution" in reports[5].reason
    # no actuation poles at all, one unclassified pole
    odd = PolymaxPole(**{**pole(90.0, "actuation").__dict__, "residue": np.array([[0, 1.0, 0, 0, 0, 0], [0] * 6],
                                                                                   dtype=complex)})
    poles = tuple(pole(fi, t) for fi, (t, _) in zip(f, TABLE1, strict=True) if t != "actuation") + (odd,)
    reports, classes = match_modes(poles, U_RMS, OUTPUTS, INPUTS, NOMINAL, MatchingParams())
    assert classes[-1].mode_type is None
    for k in (2, 6):
        assert "no stable pole of type actuation identified" in reports[k].reason
        assert "unclassified poles at 90.00 Hz" in reports[k].reason


def test_deviation_bound():
    poles = (pole(42.2 * 1.4, "coriolis"), pole(183.0, "coriolis"), pole(500.0, "coriolis"))
    nominal = tuple(m for m in NOMINAL if m.mode_type == "coriolis")
    reports, _ = match_modes(poles, U_RMS, OUTPUTS, INPUTS, nominal, MatchingParams(max_relative_deviation=0.25))
    assert [r.identified for r in reports] == [False, True, True]
    assert "nearest at 59.08 Hz" in reports[0].reason


def test_validation():
    with pytest.raises(ValueError, match="min_share"):
        MatchingParams(min_share=0.0)
    with pytest.raises(ValueError, match="max_relative_deviation"):
        MatchingParams(max_relative_deviation=1.5)
    with pytest.raises(ValueError, match="unknown type"):
        match_modes((), U_RMS, OUTPUTS, INPUTS, (NominalMode("m", "torsion", 10.0),), MatchingParams())
