"""Transmissibility of casing accelerations to the tube's outputs (Eq. 25, Fig. 5) and to the phase (Eq. 27-28).

The 2x6 transfer matrix T(s) from the six casing accelerations a0 = [a_x, a_y, a_z, alpha_Rx, alpha_Ry,
alpha_Rz] to [y_act, y_cor] (or to [s1, s2]) of any :class:`meter.modal.ModalModel` is evaluated in modal
form, so that any frequency grid costs one small matrix product:

* At zero flow (and whenever the modal stiffness and damping are diagonal) the modes are uncoupled and the
  response is the exact second-order modal sum (Eq. 4 with Eq. 3)::

      T(s) = sum_i  row_i (-F_dis[i, :]) / (omega_i^2 + 2 zeta_i omega_i s + s^2)

  Paths with no coupling (nine of the twelve for the paper's model, Eq. 18, 19, 26) are then exactly zero.
* With flow, mdot C_red couples the modes. The modes are split into groups coupled through the
  off-diagonal stiffness/damping (for the paper's model: the out-of-plane modes 1, 3, 4, 7, 8 and the
  in-plane modes 2, 5, 6); each group's state matrix (Eq. 8) is diagonalised once, A = V Lambda V^-1, and
  T(s) = sum_k R_k / (s - lambda_k) over its poles with residues R_k = (C V)[:, k] (V^-1 B)[k, :]. This is
  exact for any flow, keeps paths between uncoupled groups exactly zero (six of the nine stay zero with
  flow for the paper's model; y_act <- a_y, y_act <- alpha_Rx and y_cor <- alpha_Rz appear through
  C_red), and falls back to a dense solve per frequency for a group whose V is ill-conditioned.

Signs follow Eq. 3: the modal force is -F_dis a0, so T_ycor,a_y(0) = -sum_i y_cor_i F_dis[i, a_y] / omega_i^2.

The phase-difference transmissibility (Eq. 27-28) is T_dphi(nu) = (2/|y_act|) T_ycor(nu) F(nu) with the
demodulator's equivalent band-pass F(nu) = L(nu - f3), L the low-pass response of :mod:`meter.lowpass`.
The linearised demodulator also maps a disturbance at nu to nu + f3 (the sum-frequency sideband), which
the paper's F omits; :func:`phase_power_gain` offers both (see :func:`demodulation_weight`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.sparse.csgraph import connected_components

from meter.lowpass import LowPassParams, response
from meter.modal import CASING_AXES, ModalModel
from paramdoc import documented, param

#: Output sets of :meth:`meter.modal.ModalModel.output_rows`.
OUTPUT_SETS: tuple[str, ...] = ("act_cor", "sensors")

#: Output names per output set.
OUTPUT_NAMES: dict[str, tuple[str, str]] = {"act_cor": ("y_act", "y_cor"), "sensors": ("s1", "s2")}

#: Demodulation sideband options (Eq. 28/29 as printed, or with the sum-frequency sideband).
SIDEBANDS: tuple[str, ...] = ("both", "paper")

#: Above this condition number of the eigenvector matrix, the pole-residue form loses too many digits
#: and the transfer matrix is evaluated by a dense solve per frequency instead.
EIGVEC_COND_LIMIT = 1e8


@documented
@dataclass(frozen=True)
class FrequencyGridParams:
    """Log-spaced frequency grid of the transmissibility figures (Fig. 5, 6).

    A 0.16 Hz wide peak at 40 Hz needs more than 10 000 points per 3 decades.
    """

    f_min_hz: float = param(1.0, "Hz", "Lower end of the range, 0 < f_min < f_max.")
    f_max_hz: float = param(1000.0, "Hz", "Upper end of the range.")
    n_points: int = param(20000, "-", "Number of points (>= 2).")
    def __post_init__(self) -> None:
        if not (np.isfinite(self.f_min_hz) and self.f_min_hz > 0):
            raise ValueError(f"f_min_hz must be positive, got {self.f_min_hz}")
        if not (np.isfinite(self.f_max_hz) and self.f_max_hz > self.f_min_hz):
            raise ValueError(f"f_max_hz must exceed f_min_hz, got {self.f_max_hz}")
        if not (isinstance(self.n_points, int) and self.n_points >= 2):
            raise ValueError(f"n_points must be an integer >= 2, got {self.n_points!r}")

    def grid(self) -> np.ndarray:
        """The frequencies [Hz]."""
        return np.geomspace(self.f_min_hz, self.f_max_hz, self.n_points)


def drive_mode_index(model: ModalModel) -> int:
    """Index (0-based) of the drive mode: the first mode of type ``"actuation"`` (mode 3 of Table 1)."""
    for i, t in enumerate(model.mode_types):
        if t == "actuation":
            return i
    raise ValueError(f"model {model.name!r} has no mode of type 'actuation'; mode_types = {model.mode_types}")


def drive_frequency_hz(model: ModalModel) -> float:
    """Drive frequency f3 [Hz]: the zero-flow natural frequency of :func:`drive_mode_index`."""
    return float(model.frequencies_hz[drive_mode_index(model)])


def _check_f(f_hz) -> np.ndarray:
    f = np.asarray(f_hz, dtype=float)
    if f.ndim != 1:
        raise ValueError(f"f_hz must be a 1-D array of frequencies [Hz], got shape {f.shape}")
    if not np.all(np.isfinite(f)):
        raise ValueError("f_hz contains NaN or inf")
    return f


def _check_flow(flow_kg_s: float) -> float:
    flow = float(flow_kg_s)
    if not np.isfinite(flow):
        raise ValueError(f"flow_kg_s must be finite, got {flow_kg_s}")
    return flow


class CasingTransfer:
    """The 2x6 transfer matrix from a0 to the outputs of ``model`` at one mass flow, ready to evaluate.

    Parameters
    ----------
    model : ModalModel
    flow_kg_s : float
        Mass flow mdot [kg/s].
    outputs : {"act_cor", "sensors"}
        ``[y_act, y_cor]`` (Eq. 15-16) or ``[s1, s2]`` (Eq. 7), both in m.

    Notes
    -----
    Calling the object with frequencies ``f_hz`` [Hz] returns an array (2, 6, nf) complex, in
    m per (m/s^2) for the translation columns and m per (rad/s^2) for the rotation columns.
    """

    def __init__(self, model: ModalModel, flow_kg_s: float = 0.0, outputs: str = "act_cor") -> None:
        if outputs not in OUTPUT_SETS:
            raise ValueError(f"outputs must be one of {OUTPUT_SETS}, got {outputs!r}")
        self.model = model
        self.flow_kg_s = _check_flow(flow_kg_s)
        self.outputs = outputs
        rows = model.output_rows(outputs)  # (2, n)
        k = model.stiffness(self.flow_kg_s)
        d = model.damping(self.flow_kg_s)
        # Groups of modes coupled through off-diagonal stiffness or damping (all single modes at zero flow;
        # with flow e.g. the out-of-plane and in-plane families). Solving each group on its own keeps
        # structurally zero paths exactly zero and the eigenproblems small.
        coupling = (k != 0) | (d != 0)
        n_groups, labels = connected_components(coupling, directed=False)
        single = np.flatnonzero(np.bincount(labels, minlength=n_groups)[labels] == 1)
        # Uncoupled modes: second-order terms, numerators (2, 6, m), omega_i^2 + 2 zeta_i omega_i s + s^2.
        self._num = rows[:, None, single] * (-model.f_dis[single].T)[None, :, :]
        self._w2 = np.diag(k)[single].copy()
        self._c1 = np.diag(d)[single].copy()
        disc = np.sqrt((self._c1 / 2.0) ** 2 - self._w2 + 0j)
        poles = [-self._c1 / 2.0 + disc, -self._c1 / 2.0 - disc]
        # Coupled groups: pole-residue form from the group's state matrix (Eq. 8), or a dense solve.
        self._lam = np.zeros(0, dtype=complex)
        self._res = np.zeros((2, 6, 0), dtype=complex)
        self._dense: list[tuple[np.ndarray, np.ndarray, np.ndarray]] = []
        for g in range(n_groups):
            idx = np.flatnonzero(labels == g)
            if idx.size == 1:
                continue
            m = idx.size
            a = np.zeros((2 * m, 2 * m))
            a[:m, m:] = np.eye(m)
            a[m:, :m] = -k[np.ix_(idx, idx)]
            a[m:, m:] = -d[np.ix_(idx, idx)]
            b = np.vstack([np.zeros((m, 6)), -model.f_dis[idx]])
            c = np.hstack([rows[:, idx], np.zeros((2, m))])
            lam, v = np.linalg.eig(a)
            poles.append(lam)
            if np.linalg.cond(v) > EIGVEC_COND_LIMIT:
                self._dense.append((a, b, c))
                continue
            left = np.linalg.solve(v, b)  # (2m, 6)
            right = c @ v  # (2, 2m)
            self._lam = np.concatenate([self._lam, lam])
            self._res = np.concatenate([self._res, right[:, None, :] * left.T[None, :, :]], axis=2)
        self.poles_rad_s = np.concatenate(poles)
        self.uncoupled = single.size == model.n_modes

    def __call__(self, f_hz) -> np.ndarray:
        f = _check_f(f_hz)
        s = 2j * np.pi * f
        den = self._w2[None, :] + self._c1[None, :] * s[:, None] + (s**2)[:, None]  # (nf, m)
        out = self._sum(self._num, 1.0 / den)
        if self._lam.size:
            out += self._sum(self._res, 1.0 / (s[:, None] - self._lam[None, :]))
        for a, b, c in self._dense:
            eye = np.eye(a.shape[0])
            x = np.linalg.solve(s[:, None, None] * eye[None] - a[None], np.broadcast_to(b, (f.size, *b.shape)))
            out += np.einsum("oj,fji->oif", c, x)
        return out

    @staticmethod
    def _sum(num: np.ndarray, inv: np.ndarray) -> np.ndarray:
        """sum_k num[o, i, k] inv[f, k] as one matrix product, shape (2, 6, nf)."""
        o, i, k = num.shape
        return (inv @ num.reshape(o * i, k).T.astype(complex)).T.reshape(o, i, -1)

    def resonances(self) -> tuple[np.ndarray, np.ndarray]:
        """Damped resonance frequencies |Im lambda|/2pi [Hz] and half-power half-widths |Re lambda|/2pi [Hz].

        One entry per pole with Im(lambda) >= 0 (each conjugate pair once), sorted by frequency.
        """
        p = self.poles_rad_s[self.poles_rad_s.imag >= 0]
        order = np.argsort(p.imag)
        p = p[order]
        return p.imag / (2 * np.pi), np.abs(p.real) / (2 * np.pi)


def transmissibility(model: ModalModel, f_hz, flow_kg_s: float = 0.0, outputs: str = "act_cor") -> np.ndarray:
    """2x6 transmissibility of casing accelerations a0 to the outputs (Eq. 25, Fig. 5).

    Parameters
    ----------
    model : ModalModel
    f_hz : (nf,) array
        Frequencies nu [Hz] (any grid, negative allowed).
    flow_kg_s : float
        Mass flow mdot [kg/s].
    outputs : {"act_cor", "sensors"}
        Rows ``[y_act, y_cor]`` or ``[s1, s2]``.

    Returns
    -------
    (2, 6, nf) complex array
        T[o, i, f]: output o [m] per casing input i [m/s^2 or rad/s^2], columns in
        :data:`meter.modal.CASING_AXES` order.
    """
    return CasingTransfer(model, flow_kg_s, outputs)(f_hz)


def static_transmissibility(model: ModalModel, flow_kg_s: float = 0.0, outputs: str = "act_cor") -> np.ndarray:
    """The zero-frequency limit T(0) = -rows K(mdot)^-1 F_dis [m per m/s^2 or rad/s^2], shape (2, 6).

    For the paper's model T_ycor,a_y(0) = -sum_i y_cor_i F_dis[i, a_y] / omega_i^2 = 1.74e-5 m/(m/s^2).
    """
    k = model.stiffness(_check_flow(flow_kg_s))
    return -model.output_rows(outputs) @ np.linalg.solve(k, model.f_dis)


def path_peaks(model: ModalModel, f_hz, flow_kg_s: float = 0.0, outputs: str = "act_cor") -> np.ndarray:
    """max over ``f_hz`` of |T[o, i]| for each of the 12 paths, shape (2, 6)."""
    return np.abs(transmissibility(model, f_hz, flow_kg_s, outputs)).max(axis=-1)


def path_label(o: int, i: int, outputs: str = "act_cor") -> str:
    """Name of path (o, i), e.g. ``"y_cor <- a_y"``."""
    return f"{OUTPUT_NAMES[outputs][o]} <- {CASING_AXES[i]}"


# ---------------------------------------------------------------------------------------------- Eq. 27-29
def _flat_or_lowpass(f_hz: np.ndarray, lowpass: LowPassParams | None, fs_hz: float) -> np.ndarray:
    if lowpass is None:
        return np.ones(f_hz.shape, dtype=complex)
    if not (np.isfinite(fs_hz) and fs_hz > 0):
        raise ValueError(f"fs_hz must be a positive sample rate [Hz], got {fs_hz}")
    return response(lowpass, f_hz, fs_hz)


def bandpass_response(f_hz, f3_hz: float, lowpass: LowPassParams | None, fs_hz: float) -> np.ndarray:
    """Eq. 28's band-pass F(nu) = L(nu - f3) (complex), L the demodulator's digital low-pass at ``fs_hz``.

    ``lowpass=None`` stands for no filter (L = 1), e.g. for closed-form checks.
    """
    f = _check_f(f_hz)
    return _flat_or_lowpass(f - float(f3_hz), lowpass, fs_hz)


def demodulation_weight(
    f_hz, f3_hz: float, lowpass: LowPassParams | None, fs_hz: float, sidebands: str = "both"
) -> np.ndarray:
    """Power weight W(nu) of a y_cor disturbance at nu in the demodulated phase, shape (nf,).

    Mixing with the drive at f3 moves a disturbance at nu to |nu - f3| and to nu + f3 (Section 3.2.1);
    the low-pass then weights each. For drive amplitude A the linearised demodulator gives
    delta_phi = (4/A) LPF[y_cor cos(omega3 t)], so the phase variance per unit y_cor variance at nu is
    (2/A)^2 W(nu) with::

        sidebands="both":  W = |L(nu - f3)|^2 + |L(nu + f3)|^2
        sidebands="paper": W = |L(nu - f3)|^2            (Eq. 28's F(nu) = L(nu - f3) only)

    The sum-frequency term matters only for weak filters (about 7 % of the variance for a 1st-order 5 Hz
    low-pass, ~1 % for 2nd order). The digital response is periodic in ``fs_hz``, so nu + f3 above
    Nyquist is weighted as the demodulator aliases it.
    """
    if sidebands not in SIDEBANDS:
        raise ValueError(f"sidebands must be one of {SIDEBANDS}, got {sidebands!r}")
    f = _check_f(f_hz)
    w = np.abs(_flat_or_lowpass(f - float(f3_hz), lowpass, fs_hz)) ** 2
    if sidebands == "both":
        w = w + np.abs(_flat_or_lowpass(f + float(f3_hz), lowpass, fs_hz)) ** 2
    return w


def _check_amplitude(drive_amplitude_m: float) -> float:
    a = float(drive_amplitude_m)
    if not (np.isfinite(a) and a > 0):
        raise ValueError(f"drive_amplitude_m (|y_act|) must be positive [m], got {drive_amplitude_m}")
    return a


def phase_transmissibility(
    model: ModalModel,
    f_hz,
    drive_amplitude_m: float,
    lowpass: LowPassParams | None,
    fs_hz: float,
    f3_hz: float | None = None,
    flow_kg_s: float = 0.0,
) -> np.ndarray:
    """Eq. 28: T_dphi,a0(nu) = (2/|y_act|) T_ycor,a0(nu) L(nu - f3), shape (6, nf) complex.

    Parameters
    ----------
    model : ModalModel
    f_hz : (nf,) array
        Disturbance frequencies nu [Hz].
    drive_amplitude_m : float
        Actuation amplitude |y_act| [m] (kept constant by the drive loop).
    lowpass : LowPassParams or None
        Demodulator low-pass (``None``: no filter).
    fs_hz : float
        Sample rate of the digital demodulator [Hz].
    f3_hz : float, optional
        Drive frequency [Hz]; default :func:`drive_frequency_hz`.
    flow_kg_s : float
        Mass flow [kg/s].

    Returns
    -------
    (6, nf) complex array [rad per (m/s^2) or rad per (rad/s^2)]. This is the paper's single-sideband
    form; for the power including the sum-frequency sideband use :func:`phase_power_gain`.
    """
    a = _check_amplitude(drive_amplitude_m)
    f = _check_f(f_hz)
    f3 = drive_frequency_hz(model) if f3_hz is None else float(f3_hz)
    t_cor = CasingTransfer(model, flow_kg_s, "act_cor")(f)[1]
    return (2.0 / a) * t_cor * bandpass_response(f, f3, lowpass, fs_hz)[None, :]


def phase_power_gain(
    model: ModalModel,
    f_hz,
    drive_amplitude_m: float,
    lowpass: LowPassParams | None,
    fs_hz: float,
    f3_hz: float | None = None,
    flow_kg_s: float = 0.0,
    sidebands: str = "both",
) -> np.ndarray:
    """|T_dphi,a0(nu)|^2 = (2/|y_act|)^2 |T_ycor,a0(nu)|^2 W(nu), shape (6, nf) [rad^2 per (m/s^2)^2 ...].

    The integrand of Eq. 29 per unit PSD; W from :func:`demodulation_weight`.
    """
    a = _check_amplitude(drive_amplitude_m)
    f = _check_f(f_hz)
    f3 = drive_frequency_hz(model) if f3_hz is None else float(f3_hz)
    t_cor = CasingTransfer(model, flow_kg_s, "act_cor")(f)[1]
    w = demodulation_weight(f, f3, lowpass, fs_hz, sidebands)
    return (2.0 / a) ** 2 * np.abs(t_cor) ** 2 * w[None, :]
