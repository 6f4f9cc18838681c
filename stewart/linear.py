"""The linear 6-DOF platform model: state space, block simulator, frequency responses.

Equation of motion in the legs-relative coordinates x_r = x - x_f (platform minus floor, about P)::

    M x_r'' + D x_r' + K x_r = J^T f_legs - M a_f          (so M x'' = J^T f_legs - D x_r' - K x_r)
    f_legs = gain * i,   tau i' + i = i_cmd,   i_cmd = R^T F_cmd / gain

The hardware's input is the coil current command i_cmd (:meth:`LinearPlatform.process_currents`, what
the controller's drive stream carries); ``process`` takes the equivalent Cartesian command F_cmd.

with K = J^T diag(k) J, D = J^T diag(c) J (see :mod:`stewart.geometry`), F_cmd the Cartesian
force/moment command at P and a_f the floor's rigid-body acceleration about P's rest position. Gravity
is left out (the static sag is the equilibrium; the preload's geometric stiffness is neglected).

State s = [x_r (6), x_r' (6), i (6, only when tau > 0)], input u = [F_cmd (6), a_f (6)], outputs (30)
in blocks of six: platform acceleration at P, casing acceleration a0 at the meter origin O, leg-axial
accelerations at the top joints (the colocated accelerometers), leg elongations, coil forces.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from stewart.geometry import (
    damping_matrix,
    force_to_legs,
    jacobian,
    mass_matrix,
    stiffness_matrix,
    transport_matrix,
)
from stewart.params import PlatformParams
from stewart.zoh import ModalZOH, Projection

#: Output blocks of :func:`state_space`, six rows each, in this order.
OUTPUT_BLOCKS: tuple[str, ...] = ("platform", "casing", "legs", "elongation", "coil_force")
#: Input blocks of :func:`state_space`, six columns each.
INPUT_BLOCKS: tuple[str, ...] = ("force", "floor")


def state_space(params: PlatformParams) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Continuous-time state space (A, B, C, D) of the platform, as in the module docstring.

    Returns arrays of shapes (n, n), (n, 12), (30, n), (30, 12) with n = 12, or 18 with coil dynamics.
    Output rows: [platform acc at P (6), a0 at the meter origin (6), leg acc (6) [m/s^2], leg
    elongation (6) [m], coil force (6) [N]]; input columns: [F_cmd (6) [N, N m], a_f (6) [m/s^2, rad/s^2]].
    """
    legs = params.legs
    jac = jacobian(legs)
    minv = np.linalg.inv(mass_matrix(params))
    k = stiffness_matrix(legs)
    d = damping_matrix(legs)
    rt = force_to_legs(legs)
    tau = params.coil.time_constant_s
    ncoil = 6 if tau > 0 else 0
    n = 12 + ncoil
    a = np.zeros((n, n))
    b = np.zeros((n, 12))
    a[:6, 6:12] = np.eye(6)
    a[6:12, :6] = -minv @ k
    a[6:12, 6:12] = -minv @ d
    b[6:12, 6:] = -np.eye(6)
    # coil force as a function of state and input: f = Cf s + Df u
    cf = np.zeros((6, n))
    df = np.zeros((6, 12))
    if ncoil:
        gain = params.coil.gain_n_per_a
        a[12:, 12:] = -np.eye(6) / tau
        b[12:, :6] = rt / (gain * tau)
        cf[:, 12:] = gain * np.eye(6)
    else:
        df[:, :6] = rt
    a[6:12, :] += minv @ jac.T @ cf
    b[6:12, :] += minv @ jac.T @ df
    # absolute platform acceleration x'' = M^-1 (J^T f - K x_r - D x_r')
    cp = np.zeros((6, n))
    cp[:, :6] = -minv @ k
    cp[:, 6:12] = -minv @ d
    cp += minv @ jac.T @ cf
    dp = minv @ jac.T @ df
    t_o = transport_matrix(params.meter_origin_m)
    c_el = np.zeros((6, n))
    c_el[:, :6] = jac
    c = np.vstack([cp, t_o @ cp, jac @ cp, c_el, cf])
    dd = np.vstack([dp, t_o @ dp, jac @ dp, np.zeros((6, 12)), df])
    return a, b, c, dd


def _rows(name: str, table: tuple[str, ...], kind: str) -> slice:
    if name not in table:
        raise ValueError(f"{kind} must be one of {table}, got {name!r}")
    i = table.index(name)
    return slice(6 * i, 6 * i + 6)


def frequency_response(
    params: PlatformParams,
    f_hz: np.ndarray,
    fs_hz: float | None = None,
    output: str = "casing",
    input: str = "force",
) -> np.ndarray:
    """Frequency response H (6, 6, nf) from an input block to an output block.

    Parameters
    ----------
    params : PlatformParams
    f_hz : (nf,) array
        Frequencies [Hz].
    fs_hz : float, optional
        If given, the response of the exact-ZOH discrete model at this sample rate (what
        :class:`LinearPlatform` produces, including the hold's half-sample delay); otherwise the
        continuous-time response.
    output : str
        One of :data:`OUTPUT_BLOCKS`; default ``"casing"``: a0 at the meter origin [m/s^2, rad/s^2].
    input : str
        ``"force"`` (Cartesian force/moment command at P [N, N m]) or ``"floor"`` (floor acceleration).

    Returns
    -------
    H : (6, 6, nf) complex array
        ``H[i, j, k]``: output i per unit input j at ``f_hz[k]``.
    """
    f = np.asarray(f_hz, dtype=float)
    if f.ndim != 1 or not np.all(np.isfinite(f)):
        raise ValueError("f_hz must be a finite 1-D array")
    a, b, c, d = state_space(params)
    rows = _rows(output, OUTPUT_BLOCKS, "output")
    cols = _rows(input, INPUT_BLOCKS, "input")
    b, c, d = b[:, cols], c[rows], d[rows, cols]
    if fs_hz is None:
        s = 2j * np.pi * f
    else:
        from scipy.signal import cont2discrete

        if np.any(np.abs(f) > fs_hz / 2):
            raise ValueError(f"f_hz must not exceed Nyquist ({fs_hz / 2} Hz)")
        a, b, c, d, _ = cont2discrete((a, b, c, d), 1.0 / fs_hz, method="zoh")
        s = np.exp(2j * np.pi * f / fs_hz)
    # Diagonalise once: (sI - A)^-1 B = V diag(1 / (s - lambda)) V^-1 B, one vectorised product for all s.
    lam, v = np.linalg.eig(a)
    left = c @ v  # (6, n)
    right = np.linalg.solve(v, b)  # (n, 6)
    h = np.einsum("in,kn,nj->ijk", left, 1.0 / (s[:, None] - lam[None, :]), right) + d[:, :, None]
    return h


@dataclass(frozen=True)
class PlatformBlock:
    """One block of platform output, samples ``first_sample .. first_sample + n - 1``.

    Attributes
    ----------
    first_sample : int
        Absolute index of the block's first sample.
    fs_hz : float
        Sample rate [Hz].
    platform_acceleration : (6, n) array
        Cartesian acceleration of the platform at P [m/s^2, rad/s^2] (absolute, inertial).
    casing_acceleration : (6, n) array
        a0 = [a_x, a_y, a_z, alpha_Rx, alpha_Ry, alpha_Rz] at the meter origin O, the meter's input.
    leg_acceleration : (6, n) array
        Acceleration along each leg axis at its top joint [m/s^2] (what the colocated sensors feel).
    leg_elongation : (6, n) array
        Leg elongations q = J (x - x_f) [m].
    coil_force : (6, n) array
        Force of each voice coil along its leg [N] (positive lengthens the leg).
    """

    first_sample: int
    fs_hz: float
    platform_acceleration: np.ndarray
    casing_acceleration: np.ndarray
    leg_acceleration: np.ndarray
    leg_elongation: np.ndarray
    coil_force: np.ndarray

    @property
    def n_samples(self) -> int:
        return self.platform_acceleration.shape[1]


def force_to_current(params: PlatformParams) -> np.ndarray:
    """The static map (6, 6) i_cmd = R^T F_cmd / gain: coil current commands [A] for a Cartesian
    force/moment command F_cmd at P [N, N m], from the actuator geometry and the coil's motor constant.

    This is the output transformation a shaker controller is configured with (legs and motor constants
    from the drawing and the data sheet), not a dynamic model of the platform.
    """
    return force_to_legs(params.legs) / params.coil.gain_n_per_a


def current_to_force_command(params: PlatformParams) -> np.ndarray:
    """The inverse of :func:`force_to_current` (6, 6): the Cartesian command F_cmd = gain J^T i_cmd
    [N, N m] whose coil currents are i_cmd [A] (R^T = J^-T)."""
    return params.coil.gain_n_per_a * jacobian(params.legs).T


def _currents(current_cmd) -> np.ndarray:
    i = np.asarray(current_cmd, dtype=float)
    if i.ndim != 2 or i.shape[0] != 6:
        raise ValueError(f"current_cmd must have shape (6, n), got {i.shape}")
    if not np.all(np.isfinite(i)):
        raise ValueError("current_cmd contains NaN or inf")
    return i


def check_inputs(force_cmd, floor_acc) -> tuple[np.ndarray, np.ndarray]:
    """Validate ``process`` inputs: (6, n) finite force command, floor (6, n) or None (zeros)."""
    f = np.asarray(force_cmd, dtype=float)
    if f.ndim != 2 or f.shape[0] != 6:
        raise ValueError(f"force_cmd must have shape (6, n), got {f.shape}")
    if not np.all(np.isfinite(f)):
        raise ValueError("force_cmd contains NaN or inf")
    if floor_acc is None:
        a = np.zeros_like(f)
    else:
        a = np.asarray(floor_acc, dtype=float)
        if a.shape != f.shape:
            raise ValueError(f"floor_acc must have the shape of force_cmd {f.shape}, got {a.shape}")
        if not np.all(np.isfinite(a)):
            raise ValueError("floor_acc contains NaN or inf")
    return f, a


class LinearPlatform:
    """Stateful block simulator of the linear 6-DOF platform (exact ZOH, any block size).

    Parameters
    ----------
    params : PlatformParams
    fs_hz : float
        Sample rate [Hz]; inputs are held constant over each sample.
    """

    def __init__(self, params: PlatformParams, fs_hz: float) -> None:
        if not (isinstance(fs_hz, int | float) and np.isfinite(fs_hz) and fs_hz > 0):
            raise ValueError(f"fs_hz must be a positive number, got {fs_hz!r}")
        self.params = params
        self.fs_hz = float(fs_hz)
        self._sim = ModalZOH(*state_space(params), fs_hz=self.fs_hz)
        self._current_to_force = current_to_force_command(params)
        self._projections: dict[tuple[tuple[str, ...], bool], Projection] = {}
        self._n_states = 18 if params.coil.time_constant_s > 0 else 12
        self.first_sample = 0

    def reset(self) -> None:
        """Back to rest at sample 0."""
        self._sim.reset()
        self.first_sample = 0

    def set_state(self, x_rel_m: np.ndarray, v_rel_m_s: np.ndarray | None = None) -> None:
        """Start from a displacement x_r (6,) [m, rad] and velocity (6,) relative to the floor (coils at 0)."""
        s = np.zeros(self._n_states)
        s[:6] = np.asarray(x_rel_m, dtype=float)
        if v_rel_m_s is not None:
            s[6:12] = np.asarray(v_rel_m_s, dtype=float)
        self._sim.set_state(s)

    def process_currents(self, current_cmd: np.ndarray, floor_acc: np.ndarray | None = None) -> PlatformBlock:
        """Advance by one block driven by the six coil current commands i_cmd (6, n) [A]; see :meth:`process`."""
        return self.process(self._current_to_force @ _currents(current_cmd), floor_acc)

    def process_currents_selected(self, current_cmd: np.ndarray, floor_acc: np.ndarray | None = None,
                                  outputs: tuple[str, ...] = OUTPUT_BLOCKS) -> dict[str, np.ndarray]:
        """:meth:`process_currents` computing only the ``outputs`` blocks (of :data:`OUTPUT_BLOCKS`), by name.

        The same state advance and the same numbers (a still floor costs nothing here: its inputs are
        left out, not multiplied as zeros); what a stage that publishes a few outputs uses.
        """
        i = _currents(current_cmd)
        key = (tuple(outputs), floor_acc is not None)
        proj = self._projections.get(key)
        if proj is None:
            unknown = [o for o in outputs if o not in OUTPUT_BLOCKS]
            if unknown:
                raise ValueError(f"outputs must be among {OUTPUT_BLOCKS}, got {unknown}")
            rows = np.concatenate([np.arange(6 * OUTPUT_BLOCKS.index(o), 6 * OUTPUT_BLOCKS.index(o) + 6)
                                   for o in outputs])
            # u = [F_cmd; a_f], or F_cmd alone for a still floor (the selections are exact)
            input_map = np.eye(12) if key[1] else np.eye(12, 6)
            proj = self._projections[key] = self._sim.projection(input_map, rows)
        f = self._current_to_force @ i
        if floor_acc is None:
            v = f
        else:
            a = np.asarray(floor_acc, dtype=float)
            if a.shape != i.shape:
                raise ValueError(f"floor_acc must have the shape of current_cmd {i.shape}, got {a.shape}")
            if not np.all(np.isfinite(a)):
                raise ValueError("floor_acc contains NaN or inf")
            v = np.vstack([f, a])
        y = self._sim.process_projected(v, proj)
        self.first_sample += i.shape[1]
        return {name: y[6 * j:6 * j + 6] for j, name in enumerate(outputs)}

    def process(self, force_cmd: np.ndarray, floor_acc: np.ndarray | None = None) -> PlatformBlock:
        """Advance by one block.

        Parameters
        ----------
        force_cmd : (6, n) array
            Cartesian force/moment command at P [N, N m]; the coils receive R^T F_cmd.
        floor_acc : (6, n) array or None
            Floor acceleration about P's rest position [m/s^2, rad/s^2]; None for a still floor.
        """
        f, a = check_inputs(force_cmd, floor_acc)
        y = self._sim.process(np.vstack([f, a]))
        block = PlatformBlock(
            first_sample=self.first_sample,
            fs_hz=self.fs_hz,
            platform_acceleration=y[0:6],
            casing_acceleration=y[6:12],
            leg_acceleration=y[12:18],
            leg_elongation=y[18:24],
            coil_force=y[24:30],
        )
        self.first_sample += f.shape[1]
        return block
