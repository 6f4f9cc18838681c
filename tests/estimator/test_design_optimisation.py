"""The design optimiser on cheap objectives with known constrained optima."""

import numpy as np
import pytest

from estimator.design_optimisation import (
    CONSTRAINT_NAMES,
    DesignPoint,
    OptimiseParams,
    constraint_slacks,
    optimise_design,
)

PARAMS = OptimiseParams(drive_band_hz=[80.0, 95.0], min_sensitivity_rad_s_per_kg=150.0, min_mode_distance_hz=10.0,
                        population_size=12, max_generations=200, tolerance=1e-8, seed=3)


def quadratic(centre, mode_offset_hz=30.0):
    """flow error = 1 + (a - ca)^2 + (b - cb)^2; f3 = 50 + 10 a; S = -100 b; one other mode at f3 - offset."""
    ca, cb = centre

    def evaluate(x):
        a, b = x
        f3 = 50.0 + 10.0 * a
        return DesignPoint(1.0 + (a - ca) ** 2 + (b - cb) ** 2, f3, -100.0 * b,
                           np.array([f3 - mode_offset_hz(a, b) if callable(mode_offset_hz) else f3 - mode_offset_hz,
                                     f3]), 1)
    return evaluate


def test_slacks():
    p = DesignPoint(1.0, 85.0, -160.0, np.array([40.0, 85.0, 93.0]), 1)
    np.testing.assert_allclose(constraint_slacks(p, PARAMS), [5.0, 10.0, 10.0, -2.0])


def test_drive_band_becomes_active():
    # Unconstrained optimum a = 2 puts f3 at 70 Hz, below the band: the optimum moves to a = 3 (f3 = 80 Hz).
    res = optimise_design(quadratic((2.0, 2.0)), ["a", "b"], [(0.0, 5.0), (0.0, 5.0)], PARAMS, x0=[4.0, 1.8])
    np.testing.assert_allclose(res.x, [3.0, 2.0], atol=2e-3)
    assert res.feasible and all(v >= 0 for v in res.slacks.values())
    assert res.active == ("drive_above_band_low",)
    assert res.point.flow_error_kg_s < res.reference.flow_error_kg_s
    assert res.error_reduction == pytest.approx(1 - 2.0 / (1 + 4 + 0.04), abs=1e-3)  # 5.04 at x0


def test_sensitivity_becomes_active():
    # Unconstrained b = 1 gives |S| = 100 < 150: the optimum moves to b = 1.5.
    res = optimise_design(quadratic((3.5, 1.0)), ["a", "b"], [(0.0, 5.0), (0.0, 5.0)], PARAMS)
    np.testing.assert_allclose(res.x, [3.5, 1.5], atol=2e-3)
    assert res.feasible and res.active == ("sensitivity",)
    assert res.reference is None and np.isnan(res.error_reduction)


def test_mode_distance_and_unbuildable_designs():
    # A mode 20 b Hz below f3: distance >= 10 needs b >= 0.5 (unconstrained b = 0.2); designs with a > 4
    # cannot be built (the evaluation raises), so the unconstrained a = 4.5 is out of reach too.
    inner = quadratic((4.5, 0.2), mode_offset_hz=lambda a, b: 20.0 * b)
    low_s = OptimiseParams(drive_band_hz=[50.0, 120.0], min_sensitivity_rad_s_per_kg=0.0, min_mode_distance_hz=10.0,
                           population_size=12, max_generations=200, tolerance=1e-8, seed=4)

    def evaluate(x):
        if x[0] > 4.0:
            raise ValueError("not buildable")
        return inner(x)

    res = optimise_design(evaluate, ["a", "b"], [(0.0, 5.0), (0.0, 2.0)], low_s)
    np.testing.assert_allclose(res.x, [4.0, 0.5], atol=5e-3)
    assert res.feasible and "mode_distance" in res.active
    assert set(res.slacks) == set(CONSTRAINT_NAMES)


def test_bad_bounds_and_params():
    with pytest.raises(ValueError, match="bound"):
        optimise_design(quadratic((1, 1)), ["a"], [(1.0, 0.0)], PARAMS)
    with pytest.raises(ValueError, match="drive_band_hz"):
        OptimiseParams(drive_band_hz=[90.0, 80.0])
