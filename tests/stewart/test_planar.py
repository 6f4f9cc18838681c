"""The nonlinear planar pymunk platform against the linear model."""

import numpy as np
import pytest

from bench.config import build, load_config
from stewart import geometry as g
from stewart.backends import make_platform
from stewart.excitation import FloorVibration, FloorVibrationParams, MultiSine, MultiSineParams
from stewart.linear import LinearPlatform
from stewart.planar import PymunkPlanarPlatform, planar_legs
from stewart.params import PlatformParams

PLANE = [1, 2, 3]
OUT = [0, 4, 5]


def platform_params(overrides=None) -> PlatformParams:
    cfg = load_config(overrides={"platform": overrides} if overrides else None)
    return build(PlatformParams, cfg["platform"], "platform")


@pytest.fixture(scope="module")
def params():
    return platform_params()


def zero_crossing_frequency(y, fs):
    s = np.sign(y)
    idx = np.flatnonzero(s[:-1] * s[1:] < 0)
    tz = idx + y[idx] / (y[idx] - y[idx + 1])
    return (len(tz) - 1) / 2 / ((tz[-1] - tz[0]) / fs)


def test_planar_legs_reproduce_in_plane_stiffness(params):
    # sum of k s^2 j j^T over the planar legs equals the (y, z, theta_x) block of J^T K J
    k_plane = np.zeros((3, 3))
    for leg in planar_legs(params):
        d = leg["top"] - leg["base"]
        n = d / np.linalg.norm(d)
        j = np.array([n[0], n[1], leg["top"][0] * n[1] - leg["top"][1] * n[0]])
        k_plane += leg["stiffness"] * np.outer(j, j)
    k3 = g.stiffness_matrix(params.legs)[np.ix_(PLANE, PLANE)]
    np.testing.assert_allclose(k_plane, k3, rtol=0, atol=1e-9 * np.abs(k3).max())
    assert len(planar_legs(params)) == 3  # the mirror pairs merge


def test_free_decay_frequencies_match_linear_model():
    # undamped, each in-plane mode started from its own shape; step 1/2400 s
    p = platform_params({"legs": {"damping_n_s_m": [0.0] * 6}})
    f_lin, shapes = g.in_plane_modes(p)
    fs = 2400.0
    for j in range(3):
        x0 = np.zeros(6)
        x0[PLANE] = shapes[:, j] / np.abs(shapes[:, j]).max() * 1e-4
        plat = PymunkPlanarPlatform(p, fs)
        plat.set_state(x0)
        q = plat.process(np.zeros((6, int(fs)))).leg_elongation
        f_pm = zero_crossing_frequency(q[np.argmax(np.abs(q[:, 0]))], fs)
        # brief's requirement is 2 %; semi-implicit Euler's error is ~ (omega dt)^2 / 24 = 2e-4 here
        assert f_pm == pytest.approx(f_lin[j], rel=1e-3)


def experiment(p, fs, n):
    cfg = load_config()
    force = MultiSine(build(MultiSineParams, cfg["excitation"]["multisine"], "m"), fs).next(n)
    floor = 30 * FloorVibration(build(FloorVibrationParams, cfg["excitation"]["floor"], "f"), fs).next(n)
    force[OUT] = 0
    floor[OUT] = 0
    return force, floor


def test_forced_response_matches_linear_model(params):
    # the same in-plane experiment (multi-sine forces and floor vibration) on both backends
    fs, n = 9600.0, 4800
    force, floor = experiment(params, fs, n)
    lin = LinearPlatform(params, fs).process(force, floor)
    pm = PymunkPlanarPlatform(params, fs).process(force, floor)
    for name in ("casing_acceleration", "platform_acceleration", "leg_elongation"):
        a, b = getattr(lin, name), getattr(pm, name)
        rows = PLANE if name != "leg_elongation" else slice(None)
        rel = np.sqrt(np.mean((a[rows] - b[rows]) ** 2, axis=1) / np.mean(a[rows] ** 2, axis=1))
        # discretisation differences (semi-implicit Euler, pymunk's implicit damping impulse): ~1 %
        assert np.all(rel < 0.02), (name, rel)
    assert np.all(pm.casing_acceleration[OUT] == 0)
    np.testing.assert_allclose(pm.coil_force, lin.coil_force, rtol=1e-12)


def test_block_size_invariant(params):
    fs, n = 4800.0, 1200
    force, floor = experiment(params, fs, n)
    whole = PymunkPlanarPlatform(params, fs).process(force, floor).casing_acceleration
    plat = PymunkPlanarPlatform(params, fs)
    parts = [plat.process(force[:, i : i + 250], floor[:, i : i + 250]).casing_acceleration for i in range(0, n, 250)]
    np.testing.assert_allclose(np.hstack(parts), whole, rtol=0, atol=1e-12 * np.abs(whole).max())


def test_large_stroke_is_nonlinear(params):
    # a 20 mm z displacement: the legs' geometry changes, so pymunk's frequency departs from the linear
    # one, while a 0.1 mm one does not
    p = platform_params({"legs": {"damping_n_s_m": [0.0] * 6}})
    f_lin, shapes = g.in_plane_modes(p)
    j = int(np.argmax(np.abs(shapes[1])))  # the z mode
    fs = 2400.0
    shifts = []
    for amp in (1e-4, 2e-2):
        x0 = np.zeros(6)
        x0[2] = amp
        plat = PymunkPlanarPlatform(p, fs)
        plat.set_state(x0)
        z = plat.process(np.zeros((6, int(fs)))).leg_elongation[2]
        shifts.append(abs(zero_crossing_frequency(z - z.mean(), fs) / f_lin[j] - 1))
    assert shifts[0] < 1e-3 < shifts[1]


def test_out_of_plane_input_rejected(params):
    f = np.zeros((6, 10))
    f[0] = 1.0
    with pytest.raises(ValueError, match="planar"):
        PymunkPlanarPlatform(params, 2400.0).process(f)


def test_make_platform_picks_backend():
    assert isinstance(make_platform(platform_params(), 2400.0), LinearPlatform)
    assert isinstance(make_platform(platform_params({"backend": "pymunk"}), 2400.0), PymunkPlanarPlatform)


def test_coil_currents_of_an_in_plane_command_give_its_motion(params):
    """The coils' input: the currents of an in-plane command (rounding-level out-of-plane parts) drive
    the planar model as the command itself does."""
    from stewart.linear import force_to_current

    f = np.zeros((6, 600))
    f[1] = 5.0 * np.sin(2 * np.pi * 30.0 * np.arange(600) / 24000.0)
    f[3] = 0.5 * np.cos(2 * np.pi * 45.0 * np.arange(600) / 24000.0)
    i = force_to_current(params) @ f
    a = PymunkPlanarPlatform(params, 24000.0).process_currents(i)
    b = PymunkPlanarPlatform(params, 24000.0).process(f)
    np.testing.assert_allclose(a.casing_acceleration, b.casing_acceleration, rtol=1e-9, atol=1e-9)
    sel = PymunkPlanarPlatform(params, 24000.0).process_currents_selected(i, None, ("casing", "elongation"))
    np.testing.assert_array_equal(sel["casing"], a.casing_acceleration)
    np.testing.assert_array_equal(sel["elongation"], a.leg_elongation)
