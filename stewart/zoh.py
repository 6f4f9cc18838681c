"""Exact zero-order-hold simulation of a linear state space by modal diagonalisation.

``A = V diag(lambda) V^-1``; each mode is the first-order recursion (exact ZOH)::

    z[k+1] = p z[k] + g w[k],   p = exp(lambda dt),   g = (p - 1) / lambda,   w = V^-1 B u
    y[k]   = Re(C V z[k]) + D u[k]

run as :func:`scipy.signal.lfilter` would (the same difference equations, to the bit) by the compiled
kernel :func:`dsp_kernels.modal.real_modal_sections`, every mode of a block in one call, with its state carried
between blocks, so any split of a record
gives the same result as the whole record (to rounding), and it is far faster than ``lsim``/``dlsim``
(which loop in Python). A real system's complex modes come in conjugate pairs; only the member with
positive imaginary part is run, and counted twice.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from dsp_kernels.modal import real_modal_sections
from dsp_kernels.work import WorkArrays

#: Eigenvalues whose imaginary part is below this fraction of their modulus are treated as real.
REAL_EIGENVALUE_TOL = 1e-12
#: Largest eigenvector-matrix condition number accepted (a defective or nearly defective A fails).
MAX_EIGVEC_CONDITION = 1e10
#: |lambda dt| below this uses the series of (exp(x) - 1)/x (a pole at or near the origin).
SMALL_EXPONENT = 1e-8


@dataclass(frozen=True)
class Projection:
    """A :class:`ModalZOH` seen through an input map and an output selection (:meth:`ModalZOH.projection`).

    Attributes
    ----------
    g : (n_w, q) array
        Modal inputs per input v (ZOH gain included).
    c : (r, n_w) array
        Selected outputs per modal state.
    has_d : bool
        Whether the selected feedthrough d (r, q) per input v has a nonzero entry.
    cd : (r, n_w + q) array
        ``[c, d]``: with a feedthrough, the outputs are one product of it with the states stacked on the
        inputs (one pass over the block instead of two products and a sum).
    """

    g: np.ndarray
    c: np.ndarray
    has_d: bool
    cd: np.ndarray


class ModalZOH:
    """Stateful block simulator of ``x' = A x + B u, y = C x + D u`` with exact ZOH.

    Parameters
    ----------
    A, B, C, D : arrays (n, n), (n, m), (p, n), (p, m)
        Continuous-time state space; A must be diagonalisable.
    fs_hz : float
        Sample rate [Hz]; the input is held constant over each sample.

    Notes
    -----
    ``lfilter`` on complex data is ~50x slower than on real data, so each conjugate pair runs as real
    second-order recursions with the pair's real denominator ``(1 - p q^-1)(1 - conj(p) q^-1)``: with
    ``w = w_r + i w_i`` and numerator ``N = g q^-1 (1 - conj(p) q^-1) = N_r + i N_i``,
    ``Re z = (N_r w_r - N_i w_i) / Den`` and ``Im z = (N_r w_i + N_i w_r) / Den``.
    """

    def __init__(self, A: np.ndarray, B: np.ndarray, C: np.ndarray, D: np.ndarray, fs_hz: float) -> None:
        A, B, C, D = (np.asarray(a, dtype=float) for a in (A, B, C, D))
        n = A.shape[0]
        if A.shape != (n, n) or B.shape[0] != n or C.shape[1] != n or D.shape != (C.shape[0], B.shape[1]):
            raise ValueError(f"inconsistent state-space shapes A{A.shape} B{B.shape} C{C.shape} D{D.shape}")
        if not (np.isfinite(fs_hz) and fs_hz > 0):
            raise ValueError(f"fs_hz must be positive, got {fs_hz}")
        self.fs_hz = float(fs_hz)
        self.n_inputs = B.shape[1]
        self.n_outputs = C.shape[0]
        self._d = D
        self._has_d = bool(np.any(D))
        lam, vec = np.linalg.eig(A)
        cond = np.linalg.cond(vec)
        if not np.isfinite(cond) or cond > MAX_EIGVEC_CONDITION:
            raise ValueError(f"A is not (safely) diagonalisable: cond(V) = {cond:.3g}")
        vinv = np.linalg.inv(vec)
        is_real = np.abs(lam.imag) <= REAL_EIGENVALUE_TOL * np.maximum(np.abs(lam), 1.0)
        dt = 1.0 / self.fs_hz
        x = lam * dt
        p = np.exp(x)
        small = np.abs(x) < SMALL_EXPONENT
        g = np.where(small, dt * (1 + x / 2), (p - 1) / np.where(small, 1.0, lam))
        real_idx = np.flatnonzero(is_real)
        pair_idx = np.flatnonzero(~is_real & (lam.imag > 0))
        self.eigenvalues = np.concatenate([lam[real_idx].real, lam[pair_idx]])
        # real poles: z[k+1] = p z[k] + g w[k]
        self._real_p = p[real_idx].real
        self._real_g = g[real_idx].real
        self._real_b1 = self._real_g.copy()  # lfilter([0, g], [1, -p]) coefficients
        self._real_a1 = -self._real_p
        # conjugate pairs: real denominators and the real/imaginary parts of the numerators
        pc, gc = p[pair_idx], g[pair_idx]
        self._den = np.column_stack([np.ones(pc.size), -2 * pc.real, np.abs(pc) ** 2])
        num = np.column_stack([np.zeros(pc.size), gc, -gc * np.conj(pc)])
        self._num_r, self._num_i = num.real.copy(), num.imag.copy()
        self._p_pair = pc
        # modal inputs (real poles, then pairs' real and imaginary parts) and outputs (pairs count twice)
        vb = vinv @ B
        nr, npair = real_idx.size, pair_idx.size
        self._in = np.vstack([vb[real_idx].real, vb[pair_idx].real, vb[pair_idx].imag])
        cv = C @ vec
        self._out = np.hstack([cv[:, real_idx].real, 2 * cv[:, pair_idx].real, -2 * cv[:, pair_idx].imag])
        self._vinv_real = vinv[real_idx].real
        self._vinv_pair = vinv[pair_idx]
        self._nr, self._npair = nr, npair
        self._work = WorkArrays()
        self.reset()
        # Load the compiled kernel now (compile it after an install), not on the first block.
        empty = np.zeros((self._in.shape[0], 0))
        real_modal_sections(self._real_b1, self._real_a1, self._zi_real, self._num_r, self._num_i, self._den,
                            self._zi_a, self._zi_b, empty, empty.copy())

    @property
    def n_modes(self) -> int:
        """Number of modal recursions run (one per real pole or conjugate pair)."""
        return self._nr + self._npair

    def reset(self) -> None:
        """Back to the zero state."""
        self._zi_real = np.zeros(self._nr)
        # per pair: filter N_r/Den and N_i/Den, each on the two rows [w_r, w_i], each with 2 states
        self._zi_a = np.zeros((self._npair, 2, 2))
        self._zi_b = np.zeros((self._npair, 2, 2))

    def set_state(self, x0: np.ndarray) -> None:
        """Set the physical state x (n,) before the next sample (inputs before it taken as zero)."""
        x0 = np.asarray(x0, dtype=float)
        self.reset()
        self._zi_real = self._vinv_real @ x0
        z0 = self._vinv_pair @ x0
        z1 = self._p_pair * z0
        # transposed direct form II with zero input: y0 = s1, y1 = -a1 y0 + s2
        for part, row in ((np.real, 0), (np.imag, 1)):
            y0, y1 = part(z0), part(z1)
            self._zi_a[:, row, 0] = y0
            self._zi_a[:, row, 1] = y1 + self._den[:, 1] * y0

    def projection(self, input_map: np.ndarray, rows: np.ndarray) -> Projection:
        """The simulator seen through ``u = input_map @ v`` with only the outputs ``rows``, for
        :meth:`process_projected` (the matrices folded once, not per block)."""
        input_map = np.asarray(input_map, dtype=float)
        if input_map.ndim != 2 or input_map.shape[0] != self.n_inputs:
            raise ValueError(f"input_map must have {self.n_inputs} rows, got shape {input_map.shape}")
        d = np.ascontiguousarray(self._d[rows] @ input_map)
        c = np.ascontiguousarray(self._out[rows])
        return Projection(np.ascontiguousarray(self._in @ input_map), c, bool(np.any(d)),
                          np.ascontiguousarray(np.hstack([c, d])))

    def process_projected(self, v: np.ndarray, proj: Projection) -> np.ndarray:
        """The outputs ``rows`` of :meth:`process` for ``u = input_map @ v`` (``proj`` from
        :meth:`projection`): y (len(rows), k) for v (q, k), the state carrying over as in :meth:`process`.
        Equal to ``process(input_map @ v)[rows]`` to rounding (the products are associated differently)."""
        k = v.shape[1]
        n_w = proj.g.shape[0]
        # Work arrays kept from block to block (dsp_kernels.work); with a feedthrough the states go into the
        # top rows of [z; v], for one product with [c, d].
        w = self._work.get("w", n_w, k)
        np.matmul(proj.g, v, out=w)
        zv = self._work.get("zv", n_w + v.shape[0] if proj.has_d else n_w, k)
        real_modal_sections(self._real_b1, self._real_a1, self._zi_real, self._num_r, self._num_i, self._den,
                            self._zi_a, self._zi_b, w, zv[:n_w])
        if not proj.has_d:
            return proj.c @ zv
        zv[n_w:] = v
        return proj.cd @ zv

    def process(self, u: np.ndarray) -> np.ndarray:
        """Outputs y (p, k) for the inputs u (m, k); the state carries over to the next call."""
        k = u.shape[1]
        if k == 0:
            return np.zeros((self.n_outputs, 0))
        w = self._in @ u
        z = np.empty_like(w)
        real_modal_sections(self._real_b1, self._real_a1, self._zi_real, self._num_r, self._num_i, self._den,
                            self._zi_a, self._zi_b, w, z)
        y = self._out @ z
        if self._has_d:
            y += self._d @ u
        return y
