"""The linear platform simulator: exact ZOH, block-size invariance, frequency responses."""

import dataclasses

import numpy as np
import pytest
from scipy import signal

from bench.config import build, load_config
from stewart import geometry as g
from stewart.linear import LinearPlatform, current_to_force_command, force_to_current, frequency_response, state_space
from stewart.params import PlatformParams

FS = 24000.0


def platform_params(overrides=None) -> PlatformParams:
    cfg = load_config(overrides={"platform": overrides} if overrides else None)
    return build(PlatformParams, cfg["platform"], "platform")


@pytest.fixture(scope="module")
def params():
    return platform_params()


def stack(block):
    return np.vstack([block.platform_acceleration, block.casing_acceleration, block.leg_acceleration,
                      block.leg_elongation, block.coil_force])


def inputs(n, seed=0):
    rng = np.random.default_rng(seed)
    return rng.standard_normal((6, n)), 0.1 * rng.standard_normal((6, n))


@pytest.mark.parametrize("tau", [0.0, 5e-4])
def test_equals_dlsim_zoh(tau):
    p = platform_params({"coil": {"time_constant_s": tau}})
    f, a = inputs(3000)
    A, B, C, D = state_space(p)
    ad, bd, cd, dd, _ = signal.cont2discrete((A, B, C, D), 1 / FS, method="zoh")
    _, y_ref, _ = signal.dlsim((ad, bd, cd, dd, 1 / FS), np.vstack([f, a]).T)
    y = stack(LinearPlatform(p, FS).process(f, a))
    scale = np.abs(y_ref).max(axis=0)
    np.testing.assert_allclose(y, y_ref.T, rtol=0, atol=1e-9 * scale.max())
    # and row by row relative to each output's own size
    assert np.all(np.abs(y - y_ref.T).max(axis=1) <= 1e-9 * scale)


def test_block_size_invariance(params):
    f, a = inputs(24000, seed=1)
    whole = stack(LinearPlatform(params, FS).process(f, a))
    for bs in (240, 1000):
        plat = LinearPlatform(params, FS)
        parts = [stack(plat.process(f[:, i : i + bs], a[:, i : i + bs])) for i in range(0, 24000, bs)]
        y = np.hstack(parts)
        for row in range(whole.shape[0]):
            np.testing.assert_allclose(y[row], whole[row], rtol=0, atol=1e-12 * np.abs(whole[row]).max())
        assert plat.first_sample == 24000


@pytest.mark.parametrize("tau", [0.0, 5e-4])
@pytest.mark.parametrize("with_floor", [False, True])
def test_selected_outputs_are_those_of_the_full_block(tau, with_floor):
    """process_currents_selected: the chosen output blocks of process_currents (to rounding), the same
    state advance, and exactly the same result for any block split (240, 1000, 24 000 samples)."""
    p = platform_params({"coil": {"time_constant_s": tau}})
    rng = np.random.default_rng(6)
    i = 0.1 * rng.standard_normal((6, 24000))
    floor = 0.1 * rng.standard_normal((6, 24000)) if with_floor else None
    full = LinearPlatform(p, FS).process_currents(i, floor)
    names = ("casing", "legs", "elongation")
    for bs in (240, 1000, 24000):
        plat = LinearPlatform(p, FS)
        parts = [plat.process_currents_selected(i[:, k:k + bs], None if floor is None else floor[:, k:k + bs], names)
                 for k in range(0, 24000, bs)]
        got = {name: np.hstack([b[name] for b in parts]) for name in names}
        if bs == 240:
            first = got
        for name in names:
            np.testing.assert_array_equal(got[name], first[name])
        assert plat.first_sample == 24000
    for name, attr in zip(names, ("casing_acceleration", "leg_acceleration", "leg_elongation"), strict=True):
        want = getattr(full, attr)
        np.testing.assert_allclose(first[name], want, rtol=0, atol=1e-13 * np.abs(want).max())
    # the state carried on: one more block through the full path continues the full record
    plat = LinearPlatform(p, FS)
    plat.process_currents_selected(i[:, :12000], None if floor is None else floor[:, :12000], ("casing",))
    rest = plat.process_currents(i[:, 12000:], None if floor is None else floor[:, 12000:]).casing_acceleration
    np.testing.assert_allclose(rest, full.casing_acceleration[:, 12000:], rtol=0,
                               atol=1e-13 * np.abs(full.casing_acceleration).max())
    with pytest.raises(ValueError, match="outputs must be among"):
        LinearPlatform(p, FS).process_currents_selected(i[:, :10], None, ("casing", "speed"))


def test_static_deflection(params):
    # a constant force settles at x = K^-1 F (elongation J K^-1 F), platform acceleration -> 0
    force = np.array([1.0, -2.0, 3.0, 0.1, -0.2, 0.05])
    n = int(3 * FS)  # 3 s >> 1 / (zeta omega) ~ 0.25 s
    blk = LinearPlatform(params, FS).process(np.tile(force[:, None], n))
    q_ref = g.jacobian(params.legs) @ np.linalg.solve(g.stiffness_matrix(params.legs), force)
    np.testing.assert_allclose(blk.leg_elongation[:, -1], q_ref, rtol=1e-4)
    np.testing.assert_allclose(blk.coil_force[:, -1], g.force_to_legs(params.legs) @ force, rtol=1e-12)


def test_free_decay_frequency_matches_mode(params):
    f_modes, shapes = g.suspension_modes(params)
    zeta = params.legs.damping_n_s_m[0] / params.legs.stiffness_n_m[0] * np.pi * f_modes  # c w / (2 k)
    fs = 2400.0
    for j in (0, 5):
        plat = LinearPlatform(params, fs)
        plat.set_state(shapes[:, j] * 1e-3)
        q = plat.process(np.zeros((6, int(fs)))).leg_elongation
        y = q[np.argmax(np.abs(q[:, 0]))]
        s = np.sign(y)
        idx = np.flatnonzero(s[:-1] * s[1:] < 0)
        tz = idx + y[idx] / (y[idx] - y[idx + 1])
        f_damped = (len(tz) - 1) / 2 / ((tz[-1] - tz[0]) / fs)
        # proportional damping: the mode shape decays as one damped mode at f sqrt(1 - zeta^2)
        assert f_damped == pytest.approx(f_modes[j] * np.sqrt(1 - zeta[j] ** 2), rel=1e-4)


def independent_response(p, f_hz, what):
    """Textbook formulas with Z = K + i w D - w^2 M: force -> T_O Z^-1 (-w^2) (J^T R^T = I),
    floor -> T_O Z^-1 (K + i w D) (absolute transmissibility)."""
    mm, kk, dd = g.mass_matrix(p), g.stiffness_matrix(p.legs), g.damping_matrix(p.legs)
    t_o = g.transport_matrix(p.meter_origin_m)
    out = []
    for f in f_hz:
        w = 2 * np.pi * f
        z = kk + 1j * w * dd - w**2 * mm
        num = -(w**2) * np.eye(6) if what == "force" else kk + 1j * w * dd
        out.append(t_o @ np.linalg.solve(z, num))
    return np.moveaxis(np.array(out), 0, -1)


def test_frequency_response_against_textbook(params):
    f = np.array([1.0, 10.0, 20.5, 22.0, 88.0, 550.0])
    for what in ("force", "floor"):
        h = frequency_response(params, f, input=what)
        np.testing.assert_allclose(h, independent_response(params, f, what), rtol=1e-9, atol=1e-12)


def test_frequency_response_with_coil_pole():
    p = platform_params({"coil": {"time_constant_s": 5e-4}})
    p0 = platform_params()
    f = np.array([5.0, 50.0, 318.0, 1000.0])
    h = frequency_response(p, f, output="coil_force")
    h0 = frequency_response(p0, f, output="coil_force")
    lag = 1 / (1 + 2j * np.pi * f * 5e-4)
    np.testing.assert_allclose(h, h0 * lag, rtol=1e-9)


def test_discrete_response_matches_simulated_multisine(params):
    # periodic steady state of a multi-sine at lines k Hz: output line / input line = H_zoh(f)
    fs, n = 2400.0, 2400
    lines = np.array([3, 20, 21, 24, 47, 88, 300])
    t = np.arange(n) / fs
    u = np.zeros((6, n))
    u[1] = np.sum(np.cos(2 * np.pi * lines[:, None] * t + lines[:, None]), axis=0)
    plat = LinearPlatform(params, fs)
    for _ in range(5):  # transients decay as exp(-zeta w t) ~ exp(-3.8 t)
        blk = plat.process(u)
    y = np.fft.rfft(blk.casing_acceleration, axis=1)[:, lines]
    x = np.fft.rfft(u[1])[lines]
    h = frequency_response(params, lines.astype(float), fs_hz=fs)[:, 1, :]
    np.testing.assert_allclose(y / x, h, rtol=1e-4, atol=1e-6 * np.abs(h).max())


def test_high_frequency_force_response_is_mass_line(params):
    # far above the suspension the platform is a free mass: a0 = T_O M^-1 F
    h = frequency_response(params, np.array([20000.0]))[:, :, 0]
    free = g.transport_matrix(params.meter_origin_m) @ np.linalg.inv(g.mass_matrix(params))
    np.testing.assert_allclose(h.real, free, rtol=0, atol=1e-5 * np.abs(free).max())


def test_rotation_moves_meter_origin_in_y(params):
    # a moment about x rotates the platform; at O (above P) that is also a y-acceleration (Sec. 5.1)
    h = frequency_response(params, np.array([300.0]))[:, :, 0]
    a_y, alpha_x = h[1, 3], h[3, 3]
    z_rel = params.meter_origin_m[2]
    # a_y(O) = a_y(P) - z alpha_x: the y-share beyond P's own motion is the lever arm
    h_p = frequency_response(params, np.array([300.0]), output="platform")[:, :, 0]
    assert a_y == pytest.approx(h_p[1, 3] - z_rel * alpha_x, rel=1e-12)
    assert abs(a_y) > 0.01 * abs(alpha_x)


@pytest.mark.parametrize(
    ("force", "floor", "message"),
    [
        (np.zeros((5, 10)), None, "force_cmd"),
        (np.full((6, 10), np.nan), None, "NaN"),
        (np.zeros((6, 10)), np.zeros((6, 9)), "floor_acc"),
        (np.zeros((6, 10)), np.full((6, 10), np.inf), "floor_acc"),
    ],
)
def test_bad_inputs(params, force, floor, message):
    with pytest.raises(ValueError, match=message):
        LinearPlatform(params, FS).process(force, floor)


def test_bad_sample_rate(params):
    with pytest.raises(ValueError, match="fs_hz"):
        LinearPlatform(params, -1.0)
    with pytest.raises(ValueError, match="Nyquist"):
        frequency_response(params, np.array([2000.0]), fs_hz=2400.0)


def test_coil_currents_drive_the_legs_with_gain_times_current(params):
    """The hardware's input: coil current commands i (6, n) [A]; each coil pushes gain * i along its leg."""
    ideal = dataclasses.replace(params, coil=dataclasses.replace(params.coil, time_constant_s=0.0))
    rng = np.random.default_rng(5)
    i = 0.1 * rng.standard_normal((6, 480))
    block = LinearPlatform(ideal, FS).process_currents(i)
    np.testing.assert_allclose(block.coil_force, ideal.coil.gain_n_per_a * i, rtol=1e-12, atol=1e-12)
    # The same motion as the Cartesian command whose currents these are (the static output transformation).
    f_cmd = current_to_force_command(ideal) @ i
    np.testing.assert_allclose(force_to_current(ideal) @ f_cmd, i, rtol=1e-12, atol=1e-15)
    ref = LinearPlatform(ideal, FS).process(f_cmd)
    np.testing.assert_array_equal(block.casing_acceleration, ref.casing_acceleration)
    with pytest.raises(ValueError, match=r"current_cmd must have shape \(6, n\)"):
        LinearPlatform(ideal, FS).process_currents(np.zeros((5, 3)))
