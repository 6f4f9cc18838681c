"""Synthetic modal models for the modal-identification tests: exact FRFs and periodic time simulation."""

from __future__ import annotations

import numpy as np
from scipy import signal


def poles_of(fn_hz: np.ndarray, zeta: np.ndarray) -> np.ndarray:
    """lambda = omega_n (-zeta + j sqrt(1 - zeta^2)) [rad/s]."""
    w = 2 * np.pi * np.asarray(fn_hz, dtype=float)
    z = np.asarray(zeta, dtype=float)
    return w * (-z + 1j * np.sqrt(1 - z**2))


def random_residues(rng: np.random.Generator, lam: np.ndarray, n_out: int, n_in: int) -> np.ndarray:
    """Rank-one residues psi l^T (n_modes, n_out, n_in) giving peaks of order 1 (|R| ~ zeta omega)."""
    psi = rng.standard_normal((lam.size, n_out)) + 1j * rng.standard_normal((lam.size, n_out))
    ell = rng.standard_normal((lam.size, n_in))
    return psi[:, :, None] * ell[:, None, :] * (-lam.real)[:, None, None]


def modal_frf(f_hz: np.ndarray, lam: np.ndarray, res: np.ndarray) -> np.ndarray:
    """H (n_out, n_in, n_f) = sum_n R_n / (j w - lambda_n) + conj(R_n) / (j w - conj(lambda_n))."""
    jw = 2j * np.pi * np.asarray(f_hz)[None, :]
    return (np.einsum("noi,nf->oif", res, 1 / (jw - lam[:, None]))
            + np.einsum("noi,nf->oif", res.conj(), 1 / (jw - lam.conj()[:, None])))


def add_noise(rng: np.random.Generator, h: np.ndarray, level: float) -> tuple[np.ndarray, np.ndarray]:
    """H plus circular complex noise of std ``level`` x RMS |H_oi| per FRF; returns (noisy H, sigma)."""
    sigma = level * np.sqrt(np.mean(np.abs(h) ** 2, axis=2, keepdims=True)) * np.ones(h.shape)
    noise = (rng.standard_normal(h.shape) + 1j * rng.standard_normal(h.shape)) * sigma / np.sqrt(2)
    return h + noise, sigma


def simulate_periodic_modal(
    lam: np.ndarray, psi: np.ndarray, ell: np.ndarray, fs_hz: float, u_periods: np.ndarray, n_repeat: int,
) -> tuple[np.ndarray, np.ndarray]:
    """Steady-state response of the impulse-invariant discrete modal system to repeated periods.

    The system is y = sum_n 2 Re(dt psi_n x_n), x_n[k] = p_n x_n[k-1] + ell_n . u[k], p_n = exp(lambda_n dt):
    its poles are exactly exp(lambda dt). Each realisation of ``u_periods`` (R, n_in, N) is repeated
    ``n_repeat`` times, starting in its periodic steady state (the filter state is set so that it
    repeats after one period), so no transient needs discarding.

    Returns
    -------
    u, y : ndarray, shapes (n_in, R n_repeat N) and (n_out, R n_repeat N)
    """
    dt = 1.0 / fs_hz
    p = np.exp(lam * dt)
    n_r, n_in, n = u_periods.shape
    u_all, y_all = [], []
    for r in range(n_r):
        u = np.tile(u_periods[r], (1, n_repeat))
        y = np.zeros((psi.shape[1], u.shape[1]))
        for m in range(lam.size):
            v = ell[m] @ u_periods[r]
            x_end = signal.lfilter([1.0], [1.0, -p[m]], v.astype(complex))[-1]
            s = x_end / (1 - p[m] ** n)  # periodic steady state at the end of a period
            x = signal.lfilter([1.0], [1.0, -p[m]], (ell[m] @ u).astype(complex), zi=[p[m] * s])[0]
            y += 2 * np.real(dt * psi[m][:, None] * x[None, :])
        u_all.append(u)
        y_all.append(y)
    return np.concatenate(u_all, axis=1), np.concatenate(y_all, axis=1)


def discrete_modal_frf(f_hz: np.ndarray, lam: np.ndarray, psi: np.ndarray, ell: np.ndarray,
                       fs_hz: float) -> np.ndarray:
    """Exact FRF (n_out, n_in, n_f) of the system simulated by :func:`simulate_periodic_modal`."""
    dt = 1.0 / fs_hz
    zinv = np.exp(-2j * np.pi * np.asarray(f_hz) * dt)
    h = np.zeros((psi.shape[1], ell.shape[1], zinv.size), dtype=complex)
    for m in range(lam.size):
        g = dt / (1 - np.exp(lam[m] * dt) * zinv)
        gc = dt / (1 - np.exp(np.conj(lam[m]) * dt) * zinv)
        h += psi[m][:, None, None] * ell[m][None, :, None] * g + np.conj(psi[m])[:, None, None] * ell[m][None, :, None] * gc
    return h
