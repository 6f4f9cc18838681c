"""Poly-reference least-squares complex frequency-domain modal estimator (pLSCF, "PolyMAX").

Peeters, Van der Auweraer, Guillaume & Leuridan, "The PolyMAX frequency-domain method: a new standard
for modal parameter estimation?", Shock and Vibration 11 (2004); Guillaume et al., "A poly-reference
implementation of the least-squares complex frequency-domain estimator", IMAC 21 (2003).

Model. Over an analysis band [f_lo, f_hi] every output row o of the FRF matrix H (n_out x n_in) is a
right matrix fraction with a common matrix denominator,

    H_o(omega) = N_o(omega) A(omega)^-1,   N_o = sum_r Omega_r beta_{o,r},  A = sum_r Omega_r alpha_r,
    Omega_r(omega) = z^r,  z = exp(j omega dt),  dt = 1 / (2 f_hi),

with real coefficients beta_{o,r} (1 x n_in) and alpha_r (n_in x n_in), r = 0 .. p. The linearised
error w_o(omega) (N_o - H_o A), weighted by w_o = 1 / sigma (the RMS over inputs of the FRF's standard
deviation; without sigma, 1 / RMS |H_o|, which normalises the outputs), is linear in the coefficients.
The numerator is eliminated from the normal equations (R_o, S_o, T_o the real parts of X_o^H X_o,
X_o^H Y_o, Y_o^H Y_o), leaving the reduced equations

    M alpha = 0,   M = sum_o (T_o - S_o^T R_o^-1 S_o),

solved with the constraint alpha_p = I. Because the basis is z^r, the matrices of order p are leading
sub-blocks of those of the highest order, so all orders cost one pass over the data. The poles are
lambda = ln(z) / dt for the eigenvalues z of the companion matrix of alpha^T, and the last block of
each eigenvector is the participation vector l (n_in): A(z)^T l = 0, so near the pole
H ~ v l^T / (j omega - lambda).

Stabilisation and automatic selection. For each order p = 1 .. max_order the physical poles (Im > 0,
zeta in (0, max_damping), f_n in the band) are compared with those of order p - 1: a pole is stable in
frequency, damping and vector when the nearest pole of order p - 1 is within ``frequency_tolerance``,
``damping_tolerance`` (relative) and has a participation MAC of at least ``mac_min`` (all three are
kept in the :class:`StabilisationDiagram`). Poles stable in frequency and vector (and in damping too if
``require_damping_stability``) are linked to that predecessor into chains through the orders. The
damping criterion is not required by default: under noise the pLSCF damping of the lightly damped
modes drifts by 5-15 % per order over many orders (a bias of the linearised estimator) while the
frequency and the participation vector are settled, and the damping is re-estimated by the
refinement anyway. A chain of at least ``min_stable_orders`` poles is a mode; chains that never
coexist at one order and agree within the frequency tolerance are pieces of one mode and are joined.
The mode's start pole is the median over the upper half of its chain (the higher orders, where the
model is no longer too small).

Resolution. Two neighbouring modes are flagged unresolved when they are closer than
``resolution_sigmas`` times the sum of their frequency uncertainties, or when their half-power bands
overlap (separation < zeta_1 f_1 + zeta_2 f_2) and their participation vectors are alike (MAC >=
``mac_min``). Overlapping modes with different participation (e.g. a Coriolis and an in-plane mode of
an as-built meter, driven by a_y and a_z) are separated by the poly-reference estimator, also closer
than a line spacing, and are not flagged.

Refinement, residues, uncertainty. With ``refine`` the selected poles are refined together by the
output-error fit of the modal model (:func:`estimator.lsfd.refine_poles`); the residues R_n (n_out x
n_in) then come from LSFD (:func:`estimator.lsfd.lsfd`) with upper and lower residuals. The reported
uncertainties are the refinement's formal 1-sigma (from its Jacobian and residual); the scatter over
the chain's orders is reported as well (``order_scatter_*``, the uncertainty used without
refinement, a measure of the model-order sensitivity rather than of the noise).

Why not sdypy-EMA (0.31). Its ``Model.get_poles('lscf')`` is the single-reference LSCF: ``frf`` is
(n_locations, n_freq) with one scalar common denominator, so it yields no input participation vectors
(which :mod:`estimator.mode_matching` needs to classify the modes) and cannot use the six inputs
jointly; it requires a uniform grid that it zero-fills down to DC, has no 1 / sigma weighting, and
inverts the normal equations explicitly. Its pole selection is either a GUI or
``select_closest_poles(approx_nat_freq)``, a search around given frequencies, which the task excludes.
Its LSFD (``get_constants``) is likewise single-reference ("1D, participation factor excluded") and
unweighted. So the estimator is written here (numpy only); sdypy-EMA is not a dependency.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from estimator.lsfd import local_share, lsfd, refine_poles
from paramdoc import documented, param

#: Weights below this fraction of the largest one are raised to it (noise-free lines would otherwise
#: get an infinite weight).
SIGMA_FLOOR = 1e-9


@documented
@dataclass(frozen=True)
class PolymaxParams:
    """Settings of the pLSCF estimator, the stabilisation diagram and the pole selection (config
    ``[estimator.polymax]``)."""

    max_order: int = param(24, "-", "Highest order p of the matrix denominator; order p gives p n_in poles.")
    frequency_tolerance: float = param(
        0.01, "-", "Stability in frequency: relative change of f_n from order p - 1 (1 %).")
    damping_tolerance: float = param(0.05, "-", "Stability in damping: relative change of zeta (5 %).")
    mac_min: float = param(0.98, "-", "Stability in vector: minimum MAC of the participation vectors.")
    min_stable_orders: int = param(
        6, "-", "A mode is a chain of fully stable poles over at least this many consecutive orders.")
    max_damping: float = param(0.1, "-", "Poles with zeta outside (0, max_damping) are not physical for this structure.")
    require_damping_stability: bool = param(
        False, "-", "Link poles into chains only when also stable in damping (classic \"s\" poles); false: "
        "lightly damped modes' damping estimates scatter more than 5 % between orders while their frequency "
        "is stable (see estimator/polymax.py).")
    refine: bool = param(True, "-", "Refine the selected poles by the output-error fit of the modal model.")
    max_refinement_shift: float = param(0.005, "-", "Bound on the relative change of f_n by the refinement.")
    resolution_sigmas: float = param(
        3.0, "-", "Modes closer than this many times their summed frequency uncertainties are unresolved "
        "(reported as not identified, never as a neighbour's peak).")

    def __post_init__(self) -> None:
        if not (isinstance(self.max_order, int) and self.max_order >= 2):
            raise ValueError(f"max_order must be an integer >= 2, got {self.max_order!r}")
        for name in ("frequency_tolerance", "damping_tolerance", "max_damping"):
            value = getattr(self, name)
            if not (np.isfinite(value) and 0 < value < 1):
                raise ValueError(f"{name} must lie in (0, 1), got {value!r}")
        for name in ("require_damping_stability", "refine"):
            if not isinstance(getattr(self, name), bool):
                raise ValueError(f"{name} must be a bool, got {getattr(self, name)!r}")
        if not (np.isfinite(self.max_refinement_shift) and 0 < self.max_refinement_shift < 0.1):
            raise ValueError(f"max_refinement_shift must lie in (0, 0.1), got {self.max_refinement_shift!r}")
        if not (np.isfinite(self.resolution_sigmas) and self.resolution_sigmas >= 0):
            raise ValueError(f"resolution_sigmas must be >= 0, got {self.resolution_sigmas!r}")
        if not (np.isfinite(self.mac_min) and 0 <= self.mac_min <= 1):
            raise ValueError(f"mac_min must lie in [0, 1], got {self.mac_min!r}")
        if not (isinstance(self.min_stable_orders, int) and 2 <= self.min_stable_orders <= self.max_order):
            raise ValueError(f"min_stable_orders must be an integer in [2, max_order = {self.max_order}], "
                             f"got {self.min_stable_orders!r}")


@dataclass(frozen=True, eq=False)
class StabilisationDiagram:
    """The poles of every model order and their stability, for plotting and inspection.

    Attributes
    ----------
    orders : tuple of int
        Model orders p.
    f_hz, zeta : tuple of ndarray
        Per order, the physical poles' natural frequencies [Hz] and damping ratios [-].
    participation : tuple of ndarray
        Per order, unit-norm participation vectors, shape (n_in, n_poles).
    stable_frequency, stable_damping, stable_vector : tuple of ndarray of bool
        Per order, whether each pole passed the frequency, damping and vector criteria (all False at
        the first order).
    selected : tuple of ndarray of int
        Per order, the index of the selected mode a pole belongs to, or -1.
    """

    orders: tuple[int, ...]
    f_hz: tuple[np.ndarray, ...]
    zeta: tuple[np.ndarray, ...]
    participation: tuple[np.ndarray, ...]
    stable_frequency: tuple[np.ndarray, ...]
    stable_damping: tuple[np.ndarray, ...]
    stable_vector: tuple[np.ndarray, ...]
    selected: tuple[np.ndarray, ...]

    def stable(self, i: int) -> np.ndarray:
        """Poles of the i-th order that are stable in frequency, damping and vector."""
        return self.stable_frequency[i] & self.stable_damping[i] & self.stable_vector[i]


@dataclass(frozen=True, eq=False)
class PolymaxPole:
    """One selected mode.

    Attributes
    ----------
    frequency_hz : float
        Undamped natural frequency f_n = |lambda| / (2 pi) [Hz].
    damping_ratio : float
        zeta = -Re(lambda) / |lambda| [-].
    frequency_std_hz, damping_std : float
        1-sigma uncertainties of f_n [Hz] and zeta [-]: the refinement's formal ones, or without
        refinement the order scatter (see the module docstring).
    order_scatter_frequency_hz, order_scatter_damping : float
        Standard deviations of f_n [Hz] and zeta [-] of the pLSCF poles over the upper half of the chain.
    pole : complex
        lambda [rad/s], Im > 0.
    refined : bool
        Whether the pole comes from a converged refinement (False: the pLSCF pole).
    residue : ndarray, shape (n_out, n_in), complex
        LSFD residues R_n [unit_o / unit_i * rad/s].
    residue_std : ndarray, shape (n_out, n_in)
        Their standard errors (see :func:`estimator.lsfd.lsfd`).
    local_share : ndarray, shape (n_out, n_in)
        The mode's share of each modelled FRF at its resonance (see :func:`estimator.lsfd.local_share`).
    participation : ndarray, shape (n_in,), complex
        pLSCF participation vector (unit norm) at the chain's highest order.
    orders : tuple of int
        Orders at which the mode's chain was stable.
    unresolved : bool
        Closer to another selected mode than the resolution (see the module docstring).
    """

    frequency_hz: float
    damping_ratio: float
    frequency_std_hz: float
    damping_std: float
    order_scatter_frequency_hz: float
    order_scatter_damping: float
    pole: complex
    refined: bool
    residue: np.ndarray
    residue_std: np.ndarray
    local_share: np.ndarray
    participation: np.ndarray
    orders: tuple[int, ...]
    unresolved: bool


@dataclass(frozen=True, eq=False)
class PolymaxResult:
    """Selected modes, the stabilisation diagram and the LSFD fit.

    Attributes
    ----------
    poles : tuple of PolymaxPole
        Selected modes, by increasing frequency.
    diagram : StabilisationDiagram
        All orders' poles.
    band_hz : (float, float)
        Analysis band [Hz].
    upper_residual, lower_residual : ndarray, shape (n_out, n_in), complex
        LSFD residual terms UR and LR (the latter multiplies 1 / (j omega)^2).
    fit_error : ndarray, shape (n_out, n_in)
        Relative weighted misfit of the LSFD model per FRF, ``||w (H - model)|| / ||w H||`` [-].
    """

    poles: tuple[PolymaxPole, ...]
    diagram: StabilisationDiagram
    band_hz: tuple[float, float]
    upper_residual: np.ndarray
    lower_residual: np.ndarray
    fit_error: np.ndarray


def _check_inputs(f_hz, h, sigma, band_hz):
    """Validated band data: f (n_f,), H (n_out, n_in, n_f), sigma or None."""
    f = np.asarray(f_hz, dtype=float)
    hh = np.asarray(h)
    if hh.ndim != 3 or f.ndim != 1 or hh.shape[2] != f.size:
        raise ValueError(f"h must have shape (n_out, n_in, n_f = {f.size}), got {hh.shape}")
    lo, hi = (float(b) for b in band_hz)
    if not (0 <= lo < hi):
        raise ValueError(f"band_hz must satisfy 0 <= f_lo < f_hi, got {band_hz!r}")
    sel = (f >= lo) & (f <= hi) & np.all(np.isfinite(hh), axis=(0, 1))
    ss = None
    if sigma is not None:
        ss = np.asarray(sigma, dtype=float)
        if ss.shape != hh.shape:
            raise ValueError(f"sigma must have the shape of h {hh.shape}, got {ss.shape}")
        sel &= np.all(np.isfinite(ss), axis=(0, 1))
    if np.count_nonzero(sel) < 4:
        raise ValueError(f"fewer than 4 usable lines in the band {lo}-{hi} Hz")
    if np.any(np.diff(f[sel]) <= 0):
        raise ValueError("f_hz must increase")
    hb = hh[:, :, sel].astype(complex)
    if ss is not None:
        ss = ss[:, :, sel]
        ss = np.maximum(ss, SIGMA_FLOOR * np.max(np.abs(hb), axis=2, keepdims=True))
    return f[sel], hb, ss, (lo, hi)


def _row_weights(h: np.ndarray, sigma: np.ndarray | None) -> np.ndarray:
    """w_o(omega_k), shape (n_out, n_f): 1 / RMS_i sigma_oi, or 1 / RMS |H_o| without sigma."""
    if sigma is not None:
        return 1.0 / np.sqrt(np.mean(sigma**2, axis=1))
    rms = np.sqrt(np.mean(np.abs(h) ** 2, axis=(1, 2)))
    return np.broadcast_to(1.0 / rms[:, None], (h.shape[0], h.shape[2]))


def _reduced_blocks(f: np.ndarray, h: np.ndarray, wgt: np.ndarray, dt: float, p_max: int):
    """R_o, S_o, T_o of the highest order, summed over outputs where possible."""
    n_out, n_in, _ = h.shape
    omega = np.exp(1j * 2 * np.pi * f[:, None] * dt * np.arange(p_max + 1))  # (n_f, p+1)
    r_all, s_all, t_sum = [], [], np.zeros(((p_max + 1) * n_in,) * 2)
    for o in range(n_out):
        x = wgt[o][:, None] * omega
        y = -(x[:, :, None] * h[o].T[:, None, :]).reshape(f.size, -1)  # column r * n_in + i
        r_all.append((x.conj().T @ x).real)
        s_all.append((x.conj().T @ y).real)
        t_sum += (y.conj().T @ y).real
    return r_all, s_all, t_sum


def _poles_of_order(r_all, s_all, t_sum, p: int, n_in: int, dt: float):
    """Poles lambda [rad/s] and participation vectors (n_in, n) of the order-p denominator."""
    q = (p + 1) * n_in
    m = t_sum[:q, :q].copy()
    for r_o, s_o in zip(r_all, s_all, strict=True):
        s = s_o[:p + 1, :q]
        m -= s.T @ np.linalg.solve(r_o[:p + 1, :p + 1], s)
    m = 0.5 * (m + m.T)
    k = p * n_in
    alpha_low = -np.linalg.lstsq(m[:k, :k], m[:k, k:], rcond=None)[0]  # rows r * n_in + i, r < p
    comp = np.zeros((k, k))
    for r in range(p):  # top block row: -alpha_{p-1}^T .. -alpha_0^T
        comp[:n_in, (p - 1 - r) * n_in:(p - r) * n_in] = -alpha_low[r * n_in:(r + 1) * n_in].T
    comp[n_in:, :-n_in] = np.eye(k - n_in)
    z, v = np.linalg.eig(comp)
    with np.errstate(divide="ignore", invalid="ignore"):
        lam = np.log(z.astype(complex)) / dt
    part = v[-n_in:, :]
    norm = np.linalg.norm(part, axis=0)
    return lam, part / np.where(norm > 0, norm, 1.0)


def _mac(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """MAC between the columns of a (n, i) and b (n, j): shape (i, j)."""
    num = np.abs(a.conj().T @ b) ** 2
    den = np.outer(np.sum(np.abs(a) ** 2, axis=0), np.sum(np.abs(b) ** 2, axis=0))
    return num / np.where(den > 0, den, 1.0)


def _physical(lam: np.ndarray, band: tuple[float, float], max_damping: float) -> np.ndarray:
    """Mask of poles with Im > 0, zeta in (0, max_damping) and f_n in the band."""
    absl = np.abs(lam)
    with np.errstate(invalid="ignore", divide="ignore"):
        zeta = -lam.real / absl
    fn = absl / (2 * np.pi)
    return (np.isfinite(lam) & (lam.imag > 0) & (zeta > 0) & (zeta < max_damping)
            & (fn >= band[0]) & (fn <= band[1]))


def polymax(
    f_hz: np.ndarray,
    h: np.ndarray,
    band_hz: tuple[float, float],
    params: PolymaxParams,
    sigma: np.ndarray | None = None,
) -> PolymaxResult:
    """Identify the modes of an FRF matrix in a band: pLSCF poles, automatic selection, LSFD residues.

    Parameters
    ----------
    f_hz : ndarray, shape (n_f,)
        Frequencies [Hz], increasing (any spacing; e.g. the excited lines of a multi-sine).
    h : ndarray, shape (n_out, n_in, n_f), complex
        FRF matrix H[o, i](f) [unit_o / unit_i].
    band_hz : (float, float)
        Analysis band [Hz]; lines outside it, or with a non-finite H or sigma, are not used.
    params : PolymaxParams
        Orders, stability criteria and selection settings.
    sigma : ndarray like ``h``, optional
        Standard deviation of each FRF value, used as inverse weights in pLSCF (RMS over the inputs),
        the refinement and LSFD. From :class:`~estimator.periodic_frf.PeriodicFrf` use ``sigma_noise``
        (R (P - 1) degrees of freedom per line); ``sigma_total`` has only R - n_in and gives erratic
        weights unless R - n_in is large (>= ~6).

    Returns
    -------
    PolymaxResult
    """
    f, hb, ss, band = _check_inputs(f_hz, h, sigma, band_hz)
    n_out, n_in, _ = hb.shape
    dt = 1.0 / (2.0 * band[1])
    wgt = _row_weights(hb, ss)
    r_all, s_all, t_sum = _reduced_blocks(f, hb, wgt, dt, params.max_order)

    orders, lams, parts = [], [], []
    for p in range(1, params.max_order + 1):
        lam, part = _poles_of_order(r_all, s_all, t_sum, p, n_in, dt)
        keep = _physical(lam, band, params.max_damping)
        idx = np.argsort(np.abs(lam[keep]))
        orders.append(p)
        lams.append(lam[keep][idx])
        parts.append(part[:, keep][:, idx])

    diagram, chains = _stabilise(orders, lams, parts, params)
    modes = _select(chains, lams, params)
    lam_start = np.array([m.lam for m in modes], dtype=complex)
    refined = np.zeros(len(modes), dtype=bool)
    lam_sel = lam_start
    f_std = np.array([m.f_scatter for m in modes])
    z_std = np.array([m.zeta_scatter for m in modes])
    if params.refine and modes:
        lam_ref, f_std_ref, z_std_ref, ok = refine_poles(f, hb, lam_start, ss, params.max_refinement_shift)
        if ok:
            lam_sel, f_std, z_std = lam_ref, f_std_ref, z_std_ref
            refined[:] = True
    res, res_std, ur, lr, err = lsfd(f, hb, lam_sel, ss)
    share = local_share(lam_sel, res, ur, lr)
    fn_sel = np.abs(lam_sel) / (2 * np.pi)
    zeta_sel = -lam_sel.real / np.abs(lam_sel)
    unresolved = np.zeros(len(modes), dtype=bool)
    part_last = [parts[m.members[-1][0]][:, m.members[-1][1]] for m in modes]
    for n in range(len(modes) - 1):  # modes are sorted by frequency
        gap = fn_sel[n + 1] - fn_sel[n]
        overlap = gap < zeta_sel[n] * fn_sel[n] + zeta_sel[n + 1] * fn_sel[n + 1]
        alike = _mac(part_last[n][:, None], part_last[n + 1][:, None])[0, 0] >= params.mac_min
        if gap < params.resolution_sigmas * (f_std[n] + f_std[n + 1]) or (overlap and alike):
            unresolved[n] = unresolved[n + 1] = True
    sel_idx = tuple(np.full(lam.size, -1) for lam in lams)
    for n, m in enumerate(modes):
        for i_ord, j in m.members:
            sel_idx[i_ord][j] = n
    diagram = StabilisationDiagram(**diagram, selected=sel_idx)
    poles = tuple(
        PolymaxPole(
            frequency_hz=float(fn_sel[n]),
            damping_ratio=float(zeta_sel[n]),
            frequency_std_hz=float(f_std[n]),
            damping_std=float(z_std[n]),
            order_scatter_frequency_hz=m.f_scatter,
            order_scatter_damping=m.zeta_scatter,
            pole=complex(lam_sel[n]),
            refined=bool(refined[n]),
            residue=res[n],
            residue_std=res_std[n],
            local_share=share[n],
            participation=parts[m.members[-1][0]][:, m.members[-1][1]],
            orders=tuple(orders[i] for i, _ in m.members),
            unresolved=bool(unresolved[n]),
        )
        for n, m in enumerate(modes)
    )
    return PolymaxResult(poles=poles, diagram=diagram, band_hz=band, upper_residual=ur,
                         lower_residual=lr, fit_error=err)


def _stabilise(orders, lams, parts, params: PolymaxParams):
    """Stability flags per order and the chains of linked poles (lists of (order index, pole index))."""
    sf, sd, sv = [], [], []
    pred = []  # per order: index of the stable predecessor at the previous order, or -1
    for i, lam in enumerate(lams):
        n = lam.size
        f_ok, d_ok, v_ok = (np.zeros(n, dtype=bool) for _ in range(3))
        link = np.full(n, -1)
        if i > 0 and lams[i - 1].size and n:
            prev = lams[i - 1]
            fn, fp = np.abs(lam) / (2 * np.pi), np.abs(prev) / (2 * np.pi)
            zn, zp = -lam.real / np.abs(lam), -prev.real / np.abs(prev)
            rel = np.abs(fn[:, None] - fp[None, :]) / fp[None, :]
            j = np.argmin(rel, axis=1)
            f_ok = rel[np.arange(n), j] < params.frequency_tolerance
            d_ok = np.abs(zn - zp[j]) / zp[j] < params.damping_tolerance
            v_ok = _mac(parts[i], parts[i - 1])[np.arange(n), j] >= params.mac_min
            ok = f_ok & v_ok & (d_ok if params.require_damping_stability else True)
            # one successor per predecessor: the closest in frequency
            for jj in np.unique(j[ok]):
                cand = np.flatnonzero(ok & (j == jj))
                best = cand[np.argmin(rel[cand, jj])]
                link[best] = jj
        sf.append(f_ok)
        sd.append(d_ok)
        sv.append(v_ok)
        pred.append(link)
    # chains: follow links backwards from poles that no pole of the next order continues
    chains = []
    for i in range(len(lams) - 1, -1, -1):
        continued = set(pred[i + 1][pred[i + 1] >= 0].tolist()) if i + 1 < len(lams) else set()
        for j in range(lams[i].size):
            if j in continued or pred[i][j] < 0:
                continue
            chain, ii, jj = [], i, j
            while jj >= 0:
                chain.append((ii, jj))
                jj = pred[ii][jj]
                ii -= 1
            chains.append(chain[::-1])
    diagram = dict(
        orders=tuple(orders),
        f_hz=tuple(np.abs(lam) / (2 * np.pi) for lam in lams),
        zeta=tuple(-lam.real / np.abs(lam) for lam in lams),
        participation=tuple(parts),
        stable_frequency=tuple(sf),
        stable_damping=tuple(sd),
        stable_vector=tuple(sv),
    )
    return diagram, chains


@dataclass(frozen=True)
class _Chain:
    """A selected mode before refinement: start pole, order scatter and its (order index, pole) members."""

    lam: complex
    f_scatter: float
    zeta_scatter: float
    members: tuple[tuple[int, int], ...]


def _select(chains, lams, params: PolymaxParams) -> list[_Chain]:
    """Modes from the chains of linked poles, by increasing frequency."""
    long = sorted((c for c in chains if len(c) >= params.min_stable_orders), key=len, reverse=True)
    groups: list[list[tuple[int, int]]] = []
    for c in long:  # join pieces of one mode: never coexisting, frequencies within the tolerance
        fc = np.median([np.abs(lams[i][j]) for i, j in c])
        for g in groups:
            fg = np.median([np.abs(lams[i][j]) for i, j in g])
            if not ({i for i, _ in c} & {i for i, _ in g}) and abs(fc - fg) / fg < params.frequency_tolerance:
                g.extend(c)
                g.sort()
                break
        else:
            groups.append(list(c))
    modes = []
    for g in groups:
        lam = np.array([lams[i][j] for i, j in g[len(g) // 2:]])  # the upper half of the orders
        fn, zeta = np.abs(lam) / (2 * np.pi), -lam.real / np.abs(lam)
        f_med, z_med = float(np.median(fn)), float(np.median(zeta))
        modes.append(_Chain(
            lam=complex(2 * np.pi * f_med * (-z_med + 1j * np.sqrt(1 - z_med**2))),
            f_scatter=float(np.std(fn, ddof=1)) if fn.size > 1 else float("nan"),
            zeta_scatter=float(np.std(zeta, ddof=1)) if fn.size > 1 else float("nan"),
            members=tuple(g),
        ))
    return sorted(modes, key=lambda m: abs(m.lam))
