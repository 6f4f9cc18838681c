"""Least-squares frequency-domain (LSFD) residues and the nonlinear refinement of given poles.

Modal model of an FRF matrix over a band (lambda_n the poles, Im > 0; conjugates added so that the
impulse response is real):

    H_oi(omega) = sum_n [R_n,oi / (j omega - lambda_n) + conj(R_n,oi) / (j omega - conj(lambda_n))]
                  + UR_oi + LR_oi / (j omega)^2,

with complex residues R_n, an upper residual UR (the modes above the band) and a lower residual LR
(the modes below it). For fixed poles the model is linear in the residues and residuals: LSFD solves
it per FRF by weighted linear least squares (weights 1 / sigma).

Refinement. The pLSCF poles are linear least-squares estimates of a linearised error and are biased
when the noise is not small (the damping of the lightly damped tube modes most: ~10 % at 1 % noise).
:func:`refine_poles` therefore minimises the weighted output error of the whole modal model over the
poles, with the residues eliminated by linear least squares (variable projection, Golub & Pereyra
1973); the parameters are ln f_n and ln zeta_n. Its Jacobian gives the formal covariance of (f_n, zeta)
(1-sigma, scaled by the residual so that a wrong noise level in the weights does not bias it). For
the speed of the projection the weights are shared by the inputs of one output (RMS over inputs).
"""

from __future__ import annotations

import numpy as np
from scipy import optimize


def modal_basis(f_hz: np.ndarray, poles: np.ndarray) -> np.ndarray:
    """Complex basis (n_f, 2 n_modes + 4) of the modal model with real coefficients.

    Columns: for each mode the coefficients of Re R_n and Im R_n, then Re/Im UR, then Re/Im LR.
    """
    jw = 1j * 2 * np.pi * np.asarray(f_hz, dtype=float)
    lam = np.asarray(poles, dtype=complex).ravel()
    a = 1.0 / (jw[:, None] - lam[None, :])
    b = 1.0 / (jw[:, None] - lam.conj()[None, :])
    one = np.ones((jw.size, 1))
    return np.concatenate([a + b, 1j * (a - b), one, 1j * one, 1.0 / jw[:, None] ** 2,
                           1j / jw[:, None] ** 2], axis=1)


def _real_lstsq(basis: np.ndarray, rhs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Real x minimising ||basis x - rhs|| (complex basis, rhs (n_f,) or (n_f, k)), and (A^T A)^-1."""
    a_r = np.concatenate([basis.real, basis.imag])
    scale = np.linalg.norm(a_r, axis=0)
    scale[scale == 0] = 1.0
    b_r = np.concatenate([rhs.real, rhs.imag])
    a_s = a_r / scale
    x = np.linalg.lstsq(a_s, b_r, rcond=None)[0]
    x = x / (scale if b_r.ndim == 1 else scale[:, None])
    cov = np.linalg.pinv(a_s.T @ a_s) / np.outer(scale, scale)
    return x, cov


def lsfd(
    f_hz: np.ndarray,
    h: np.ndarray,
    poles: np.ndarray,
    sigma: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Least-squares frequency-domain residues of given poles, with upper and lower residuals.

    Parameters
    ----------
    f_hz : ndarray, shape (n_f,)
        Frequencies [Hz] (positive).
    h : ndarray, shape (n_out, n_in, n_f), complex
        FRF matrix [unit_o / unit_i].
    poles : ndarray, shape (n_modes,), complex
        Poles lambda_n [rad/s] (Im > 0); their conjugates are added.
    sigma : ndarray like ``h``, optional
        Standard deviations of ``h``, used as inverse weights per FRF and line.

    Returns
    -------
    residues : ndarray, shape (n_modes, n_out, n_in), complex
        R_n [unit_o / unit_i rad/s].
    residue_std : ndarray, shape (n_modes, n_out, n_in)
        Standard error of each residue, ``sqrt(var Re R + var Im R)``, from the linear least-squares
        covariance scaled by the weighted residual of its FRF [unit_o / unit_i rad/s].
    upper_residual, lower_residual : ndarray, shape (n_out, n_in), complex
        UR [unit_o / unit_i] and LR [unit_o / unit_i (rad/s)^2].
    fit_error : ndarray, shape (n_out, n_in)
        ``||w (H - model)|| / ||w H||`` per FRF [-].
    """
    hh = np.asarray(h, dtype=complex)
    n_out, n_in, n_f = hh.shape
    basis = modal_basis(f_hz, poles)
    n_b = basis.shape[1]
    n_m = n_b // 2 - 2
    x = np.zeros((n_out, n_in, n_b))
    var = np.zeros((n_out, n_in, n_b))
    if sigma is None:  # one solve for all FRFs
        xx, cov = _real_lstsq(basis, hh.reshape(-1, n_f).T)
        x[...] = xx.T.reshape(n_out, n_in, -1)
        var[...] = np.diag(cov)
    else:
        for o in range(n_out):
            for i in range(n_in):
                w = 1.0 / sigma[o, i]
                x[o, i], cov = _real_lstsq(basis * w[:, None], hh[o, i] * w)
                var[o, i] = np.diag(cov)
    model = np.einsum("fb,oib->oif", basis, x)
    w = np.ones(hh.shape) if sigma is None else 1.0 / np.asarray(sigma)
    resid = np.linalg.norm((hh - model) * w, axis=2)
    den = np.linalg.norm(hh * w, axis=2)
    err = resid / np.where(den > 0, den, 1.0)
    s2 = resid**2 / max(2 * n_f - n_b, 1)
    var = np.maximum(var, 0.0) * s2[:, :, None]
    residues = np.moveaxis(x[..., :n_m] + 1j * x[..., n_m:2 * n_m], 2, 0)
    residue_std = np.moveaxis(np.sqrt(var[..., :n_m] + var[..., n_m:2 * n_m]), 2, 0)
    ur = x[..., 2 * n_m] + 1j * x[..., 2 * n_m + 1]
    lr = x[..., 2 * n_m + 2] + 1j * x[..., 2 * n_m + 3]
    return residues, residue_std, ur, lr, err


def modal_model(f_hz: np.ndarray, poles: np.ndarray, residues: np.ndarray, upper_residual: np.ndarray,
                lower_residual: np.ndarray) -> np.ndarray:
    """The modal model H (n_out, n_in, n_f) of the module docstring at the frequencies ``f_hz`` [Hz]."""
    jw = 1j * 2 * np.pi * np.asarray(f_hz, dtype=float)[None, None, :]
    lam = np.asarray(poles, dtype=complex).ravel()
    h = upper_residual[:, :, None] + lower_residual[:, :, None] / jw**2
    for n in range(lam.size):
        r = residues[n][:, :, None]
        h = h + r / (jw - lam[n]) + np.conj(r) / (jw - np.conj(lam[n]))
    return h


def local_share(poles: np.ndarray, residues: np.ndarray, upper_residual: np.ndarray,
                lower_residual: np.ndarray) -> np.ndarray:
    """Each mode's share of the modelled FRF at its own resonance, shape (n_modes, n_out, n_in) [-].

    ``|R_n| / (zeta_n omega_n) / |H_model(omega_d,n)|``: the peak contribution of mode n (at the damped
    frequency omega_d = Im lambda, |j omega_d - lambda| = zeta omega_n) over the whole model there. A
    lightly damped mode that is really in an FRF dominates it at its resonance (share near 1); a small
    residue that only absorbs other modes' model error has a small share.
    """
    lam = np.asarray(poles, dtype=complex).ravel()
    out = np.zeros(residues.shape)
    for n in range(lam.size):
        h = modal_model(np.array([lam[n].imag / (2 * np.pi)]), lam, residues, upper_residual, lower_residual)[..., 0]
        peak = np.abs(residues[n]) / (-lam[n].real)
        out[n] = peak / np.maximum(np.abs(h), np.finfo(float).tiny)
    return out


def _poles(theta: np.ndarray) -> np.ndarray:
    """lambda_n from theta = [ln f_n [Hz], ln zeta_n]."""
    n = theta.size // 2
    w, z = 2 * np.pi * np.exp(theta[:n]), np.exp(theta[n:])
    return w * (-z + 1j * np.sqrt(1 - z**2))


def refine_poles(
    f_hz: np.ndarray,
    h: np.ndarray,
    poles: np.ndarray,
    sigma: np.ndarray | None = None,
    max_relative_shift: float = 0.01,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, bool]:
    """Output-error refinement of the poles of the modal model (variable projection).

    Parameters
    ----------
    f_hz : ndarray, shape (n_f,)
        Frequencies [Hz].
    h : ndarray, shape (n_out, n_in, n_f), complex
        FRF matrix [unit_o / unit_i].
    poles : ndarray, shape (n_modes,), complex
        Starting poles [rad/s] (e.g. from pLSCF), Im > 0.
    sigma : ndarray like ``h``, optional
        Standard deviations of ``h``; weights 1 / RMS over the inputs of each output (without it,
        1 / RMS |H_o| per output).
    max_relative_shift : float
        Bound on the change of each f_n (relative) [-]; zeta may change by a factor of 4 either way.

    Returns
    -------
    poles : ndarray, shape (n_modes,), complex
        Refined poles [rad/s].
    frequency_std_hz, damping_std : ndarray, shape (n_modes,)
        Formal 1-sigma uncertainties of f_n [Hz] and zeta [-] (NaN if the Jacobian is singular).
    success : bool
        Whether the optimiser converged with no parameter on its bound.
    """
    f = np.asarray(f_hz, dtype=float)
    hh = np.asarray(h, dtype=complex)
    lam0 = np.asarray(poles, dtype=complex).ravel()
    n_out, n_in, n_f = hh.shape
    if lam0.size == 0:
        return lam0, np.zeros(0), np.zeros(0), True
    if sigma is None:
        w = np.broadcast_to(1.0 / np.sqrt(np.mean(np.abs(hh) ** 2, axis=(1, 2)))[:, None], (n_out, n_f))
    else:
        w = 1.0 / np.sqrt(np.mean(np.asarray(sigma) ** 2, axis=1))
    rhs = [np.concatenate([(hh[o] * w[o]).real, (hh[o] * w[o]).imag], axis=1).T for o in range(n_out)]

    cache: dict = {}

    def project(theta: np.ndarray):
        """Per output: the weighted real basis' orthonormal Q, the coefficients and the residual."""
        key = theta.tobytes()
        if key not in cache:
            cache.clear()
            basis = modal_basis(f, _poles(theta))
            out = []
            for o in range(n_out):
                bw = basis * w[o][:, None]
                a_r = np.concatenate([bw.real, bw.imag])
                q, r = np.linalg.qr(a_r)
                qb = q.T @ rhs[o]
                out.append((q, np.linalg.solve(r, qb), rhs[o] - q @ qb))
            cache[key] = out
        return cache[key]

    def residual(theta: np.ndarray) -> np.ndarray:
        return np.concatenate([res.ravel() for _, _, res in project(theta)])

    def jacobian(theta: np.ndarray) -> np.ndarray:
        """Kaufman's variable-projection Jacobian -(I - Q Q^T) (dA/dtheta) x."""
        n = theta.size // 2
        lam = _poles(theta)
        jw = 1j * 2 * np.pi * f
        a2 = 1.0 / (jw[:, None] - lam[None, :]) ** 2
        b2 = 1.0 / (jw[:, None] - lam.conj()[None, :]) ** 2
        zeta = np.exp(theta[n:])
        wn = np.abs(lam)
        dlam = np.concatenate([lam, zeta * wn * (-1.0 - 1j * zeta / np.sqrt(1 - zeta**2))])  # d lambda / d theta
        mode = np.concatenate([np.arange(n), np.arange(n)])
        d, dc = dlam[None, :], np.conj(dlam)[None, :]
        c1 = a2[:, mode] * d + b2[:, mode] * dc  # (n_f, 2n): d(column of Re R) / d theta_k
        c2 = 1j * (a2[:, mode] * d - b2[:, mode] * dc)  # d(column of Im R) / d theta_k
        jac = np.zeros((n_out, 2 * n_f, n_in, theta.size))
        for o, (q, x, _) in enumerate(project(theta)):
            # (dA/dtheta_k) x for all inputs i and parameters k at once: (n_f, n_in, 2n)
            col = (c1[:, None, :] * x[mode].T[None, :, :] + c2[:, None, :] * x[n + mode].T[None, :, :]) * w[o][:, None, None]
            col_r = np.concatenate([col.real, col.imag]).reshape(2 * n_f, -1)
            col_r -= q @ (q.T @ col_r)
            jac[o] = -col_r.reshape(2 * n_f, n_in, theta.size)
        jac = jac.reshape(-1, theta.size)
        return jac

    fn0, z0 = np.abs(lam0) / (2 * np.pi), -lam0.real / np.abs(lam0)
    theta0 = np.concatenate([np.log(fn0), np.log(z0)])
    d = np.log1p(max_relative_shift)
    lo = np.concatenate([theta0[:lam0.size] - d, theta0[lam0.size:] - np.log(4.0)])
    hi = np.concatenate([theta0[:lam0.size] + d, np.minimum(theta0[lam0.size:] + np.log(4.0), np.log(0.5))])
    sol = optimize.least_squares(residual, theta0, jac=jacobian, bounds=(lo, hi), method="trf",
                                 x_scale="jac", ftol=1e-10, xtol=1e-10, gtol=1e-10, max_nfev=100)
    lam = _poles(sol.x)
    n_res = sol.fun.size
    dof = n_res - n_out * n_in * (2 * lam.size + 4) - sol.x.size
    s2 = 2.0 * sol.cost / max(dof, 1)
    try:
        cov = np.linalg.inv(sol.jac.T @ sol.jac) * s2
        std = np.sqrt(np.maximum(np.diag(cov), 0.0))
    except np.linalg.LinAlgError:
        std = np.full(sol.x.size, np.nan)
    fn, zeta = np.exp(sol.x[:lam.size]), np.exp(sol.x[lam.size:])
    on_bound = np.any(np.isclose(sol.x, lo, rtol=0, atol=1e-9) | np.isclose(sol.x, hi, rtol=0, atol=1e-9))
    return lam, fn * std[:lam.size], zeta * std[lam.size:], bool(sol.success and not on_bound)
