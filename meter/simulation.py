"""Exact zero-order-hold simulation of the meter's state space (Eq. 8) as modal first-order recursions.

The continuous system x' = A x + B u, y = C x (Eq. 8, from :meth:`ModalModel.state_space`) is
diagonalised once, A = V diag(lambda) V^-1. In the coordinates q = V^-1 x each mode is a first-order
recursion with an exact zero-order hold on the input,

    q_i[k+1] = p_i q_i[k] + ((p_i - 1) / lambda_i) (V^-1 B u)_i[k],    p_i = exp(lambda_i dt),

which the compiled kernel :func:`dsp_kernels.instrument.modal_outputs` runs with the outputs (all modes
sample by sample, the recursion of :func:`scipy.signal.lfilter` with ``b = [0, 1]``, ``a = [1, -p]``) with
its state carried between blocks; the instrument's :func:`dsp_kernels.instrument.meter_segment` runs the
same recursion fused with its drive and demodulator. A is real, so the
eigenvalues come in conjugate pairs whose coordinates are conjugate: only the member with positive
imaginary part is simulated and the output is y[k] = Re(sum_i w_i (C V)_i q_i[k]) with w_i = 2 for a
pair and 1 for a real eigenvalue. The output at sample k uses the state x[k] (D = 0), as
:func:`scipy.signal.dlsim` does for the system :func:`scipy.signal.cont2discrete` gives with ``"zoh"``.

With flow, C_red makes A non-normal but it stays diagonalisable; :meth:`ModalSimulator.set_flow`
rebuilds the diagonalisation and carries the physical state x over.
"""

from __future__ import annotations

import cmath
import math

import numpy as np

from dsp_kernels.instrument import modal_outputs
from meter.modal import ModalModel

#: Number of inputs u = [M_act, a0 (6)] (Eq. 8).
N_INPUTS = 7

#: Samples per internal chunk of :meth:`ModalSimulator.process`: bounds the modal-input work array
#: (2 x 8 modes x 2**12 samples x 8 B = 512 KiB, in cache) whatever the caller's block size.
CHUNK_SAMPLES = 2**12

#: An eigenvalue counts as real when |Im(lambda)| <= this times |lambda| (a conjugate pair's members
#: differ from real by far more: Im/|lambda| = sqrt(1 - zeta^2)).
REAL_EIGENVALUE_RTOL = 1e-9



class ModalSimulator:
    """Block-wise exact-ZOH simulation of Eq. 8 for a :class:`~meter.modal.ModalModel`.

    Parameters
    ----------
    model : ModalModel
        The meter model (the as-built instrument or a nominal model).
    fs_hz : float
        Sample rate [Hz]; the input is held constant over each sample period 1/fs.
    flow_kg_s : float
        Mass flow mdot [kg/s] (enters A through C_red and N_red, Eq. 8).
    outputs : str
        ``"sensors"`` for y = [s1, s2] [m] or ``"act_cor"`` for y = [y_act, y_cor] [m] (Eq. 15-16).

    Notes
    -----
    :meth:`process` on any sequence of block sizes gives the same output as on the whole record (the
    modal states are carried exactly; differences are rounding, ~1e-15 relative).
    """

    def __init__(self, model: ModalModel, fs_hz: float, flow_kg_s: float = 0.0, outputs: str = "sensors"):
        if not (np.isfinite(fs_hz) and fs_hz > 0):
            raise ValueError(f"fs_hz must be positive, got {fs_hz}")
        model.output_rows(outputs)  # validates ``outputs``
        self.model = model
        self.fs_hz = float(fs_hz)
        self.dt_s = 1.0 / self.fs_hz
        self.outputs = outputs
        self._q = np.zeros(0, dtype=complex)
        self._build(self._checked_flow(flow_kg_s))
        self._q = np.zeros(self._lam.size, dtype=complex)

    # ------------------------------------------------------------------ set-up
    @staticmethod
    def _checked_flow(flow_kg_s: float) -> float:
        flow = float(flow_kg_s)
        if not np.isfinite(flow):
            raise ValueError(f"flow_kg_s must be finite, got {flow_kg_s}")
        return flow

    def _build(self, flow_kg_s: float) -> None:
        A, B, C, _ = self.model.state_space(flow_kg_s, outputs=self.outputs)
        lam_all, V = np.linalg.eig(A)
        is_real = np.abs(lam_all.imag) <= REAL_EIGENVALUE_RTOL * np.abs(lam_all)
        upper = lam_all.imag > 0
        keep = np.flatnonzero(upper | is_real)
        if 2 * np.count_nonzero(upper & ~is_real) + np.count_nonzero(is_real) != lam_all.size:
            raise ValueError("state matrix eigenvalues do not form conjugate pairs")
        V_inv = np.linalg.inv(V)
        lam = lam_all[keep]
        weight = np.where(is_real[keep], 1.0, 2.0)
        V_keep = V[:, keep]
        if np.any(is_real[keep]):
            # Real eigenvalues of a real matrix have real eigenvectors; drop the rounding imaginary part.
            r = is_real[keep]
            V_keep[:, r] = V_keep[:, r].real
        p = np.ascontiguousarray(np.exp(lam * self.dt_s), dtype=complex)
        # (p - 1)/lambda, the exact ZOH input gain; dt for a (numerically) zero eigenvalue.
        small = np.abs(lam) * self.dt_s < 1e-12
        g = np.where(small, self.dt_s, np.expm1(lam * self.dt_s) / np.where(small, 1.0, lam))
        self.flow_kg_s = flow_kg_s
        self._lam = lam
        self._p = p
        self._V = V_keep
        self._weight = weight
        self._V_inv = V_inv[keep]
        self._Bg = g[:, None] * (V_inv[keep] @ B)  # (m, 7): ZOH gain times modal input rows
        self._Cw = (C @ V_keep) * weight[None, :]  # (2, m): y = Re(Cw @ q)
        # Input-by-mode gains and output rows, the layout of the instrument's fused kernel
        # (:func:`dsp_kernels.instrument.meter_segment`).
        self._kernel_modes = np.ascontiguousarray(np.vstack([
            p.real, p.imag, self._Cw.real[0], self._Cw.imag[0], self._Cw.real[-1], self._Cw.imag[-1],
            self._Bg[:, 0].real, self._Bg[:, 0].imag]))
        self._Bg_columns = np.ascontiguousarray(np.hstack([self._Bg.real.T, self._Bg.imag.T]))  # (7, 2m)
        self._kernel_casing = np.ascontiguousarray(self._Bg_columns[1:])
        self._b_drive = 0.5 * self._Bg[:, 0]  # half the ZOH modal gain of M_act (cos = (e^+ + e^-)/2)
        self._powers_re = np.ones((lam.size, 1))  # Re, Im of p**j, j = 0.., grown on demand
        self._powers_im = np.zeros((lam.size, 1))
        self._powers_end = np.ones((lam.size, 1), dtype=complex)

    # ------------------------------------------------------------------ state
    @property
    def n_outputs(self) -> int:
        return self._Cw.shape[0]

    @property
    def eigenvalues(self) -> np.ndarray:
        """The simulated eigenvalues lambda_i [1/s] (one of each conjugate pair)."""
        return self._lam.copy()

    @property
    def state(self) -> np.ndarray:
        """Physical state x = [z, z'] (2n,) before the next sample."""
        return (self._V @ (self._weight * self._q)).real if self._q.size else np.zeros(0)

    @state.setter
    def state(self, x) -> None:
        x = np.asarray(x, dtype=float)
        if x.shape != (self._V_inv.shape[1],):
            raise ValueError(f"state must have shape ({self._V_inv.shape[1]},), got {x.shape}")
        if not np.all(np.isfinite(x)):
            raise ValueError("state contains NaN or inf")
        self._q = self._V_inv @ x

    def reset(self) -> None:
        """Set the state to rest (x = 0)."""
        self._q = np.zeros(self._lam.size, dtype=complex)

    def set_flow(self, flow_kg_s: float) -> None:
        """Change the mass flow [kg/s] from the next sample on, keeping the physical state x."""
        flow = self._checked_flow(flow_kg_s)
        if flow == self.flow_kg_s:
            return
        x = self.state
        self._build(flow)
        self.state = x

    def kernel_arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The recursion's arrays as :func:`dsp_kernels.instrument.meter_segment` takes them (two outputs).

        Returns
        -------
        modes : (8, m) float
            Re and Im of the discrete poles exp(lambda_i dt), of the two weighted output rows and of the
            ZOH gain of the first input (M_act), by mode.
        casing : (6, 2m) float
            The ZOH gains of the other six inputs (a0): ``a0.T @ casing`` gives the kernel's ``w``.
        q : (m,) complex
            The modal state itself (not a copy): the kernel advances it in place.
        """
        if self.n_outputs != 2:
            raise ValueError(f"the kernel takes two outputs, this simulator has {self.n_outputs}")
        return self._kernel_modes, self._kernel_casing, self._q

    # ------------------------------------------------------------------ simulation
    def process(self, u) -> np.ndarray:
        """Simulate one block.

        Parameters
        ----------
        u : (7, n) array
            Inputs [M_act [N m], a_x, a_y, a_z [m/s^2], alpha_Rx, alpha_Ry, alpha_Rz [rad/s^2]], held
            over each sample.

        Returns
        -------
        y : (2, n) array
            Outputs at the samples, from the state before each sample's input ([s1, s2] or
            [y_act, y_cor], [m]).
        """
        u = np.asarray(u, dtype=float)
        if u.ndim != 2 or u.shape[0] != N_INPUTS:
            raise ValueError(f"u must have shape ({N_INPUTS}, n), got {u.shape}")
        if not np.all(np.isfinite(u)):
            raise ValueError("u contains NaN or inf")
        return self._process(u)

    def _process(self, u: np.ndarray) -> np.ndarray:
        """:meth:`process` without the input checks."""
        n = u.shape[1]
        y = np.empty((self.n_outputs, n))
        for start in range(0, n, CHUNK_SAMPLES):
            stop = min(start + CHUNK_SAMPLES, n)
            # Modal inputs (V^-1 B u) times the ZOH gain, sample by sample (one BLAS product; a contiguous
            # copy first: numpy hands a strided view's product to a slow non-BLAS loop), then the recursion.
            w = np.matmul(np.ascontiguousarray(u[:, start:stop]).T, self._Bg_columns)
            modal_outputs(w, self._kernel_modes, self._q, y[:, start:stop])
        return y

    def _power_table(self, length: int):
        """Re and Im of p_i**j for j = 0..length-1 (m, length) and p_i**length (m,), cached."""
        if self._powers_re.shape[1] < length + 1:
            j = np.arange(max(length + 1, 2 * self._powers_re.shape[1]))
            powers = np.exp(np.outer(self._lam * self.dt_s, j))
            self._powers_re = np.ascontiguousarray(powers.real)
            self._powers_im = np.ascontiguousarray(powers.imag)
            self._powers_end = powers
        return self._powers_re[:, :length], self._powers_im[:, :length], self._powers_end[:, length]

    def _sinusoid_gains(self, step_rad: float):
        """Per unit moment amplitude: modal coefficients k+/-, and their output rows r+/- = Cw k+/-.

        The periodic solution of the recursion for M_act[j] = cos(theta_j), theta_j = phase + step j, is
        q_p[j] = k+ e^{i theta_j} + k- e^{-i theta_j}, with k+/- = (b/2) / (e^{+/- i step} - p).
        """
        e = cmath.exp(1j * step_rad)
        k_plus = self._b_drive / (e - self._p)
        k_minus = self._b_drive / (e.conjugate() - self._p)
        return k_plus, k_minus, self._Cw @ k_plus, self._Cw @ k_minus

    def process_sinusoid(
        self,
        amplitude: float,
        phase_rad: float,
        step_rad: float,
        start: int,
        stop: int,
        *,
        cos_sin: tuple[np.ndarray, np.ndarray] | None = None,
    ) -> np.ndarray:
        """Simulate samples j = start..stop-1 of the sampled drive M_act[j] = amplitude cos(phase + step j).

        The other inputs are zero. The result equals :meth:`process` with that input (exact closed
        form of the same recursion: q[j] = p^(j-start) (q[start] - q_p[start]) + q_p[j]), at a fraction
        of the cost, which is what the instrument's drive needs once per control period.

        Parameters
        ----------
        amplitude : float
            Moment amplitude [N m].
        phase_rad : float
            Phase at j = 0 [rad].
        step_rad : float
            Phase advance per sample, 2 pi f / fs [rad].
        start, stop : int
            Sample range within the sinusoid's own index j (0 <= start <= stop).
        cos_sin : (cos theta, sin theta), optional
            cos and sin of theta_j = phase + step j for j = start..stop-1, if the caller has them
            (the drive does); computed here otherwise.

        Returns
        -------
        y : (2, stop - start) array
        """
        if not (0 <= start <= stop):
            raise ValueError(f"need 0 <= start <= stop, got start={start}, stop={stop}")
        if not (math.isfinite(amplitude) and math.isfinite(phase_rad) and math.isfinite(step_rad)):
            raise ValueError(
                f"amplitude, phase_rad and step_rad must be finite, got {amplitude}, {phase_rad}, {step_rad}"
            )
        length = stop - start
        if length == 0:
            return np.zeros((self.n_outputs, 0))
        k_plus, k_minus, r_plus, r_minus = self._sinusoid_gains(step_rad)
        e_start = cmath.exp(1j * (phase_rad + step_rad * start))
        homogeneous = self._q - amplitude * (k_plus * e_start + k_minus * e_start.conjugate())
        p_re, p_im, p_end = self._power_table(length)
        x = self._Cw * homogeneous
        y = x.real @ p_re - x.imag @ p_im
        if cos_sin is None:
            theta = phase_rad + step_rad * np.arange(start, stop, dtype=float)
            cos_sin = (np.cos(theta), np.sin(theta))
        cos_theta, sin_theta = cos_sin
        if cos_theta.shape != (length,) or sin_theta.shape != (length,):
            raise ValueError(f"cos_sin must hold two arrays of shape ({length},)")
        # Re(r+ A e^{i theta} + r- A e^{-i theta}) = A (Re r+ + Re r-) cos theta + A (Im r- - Im r+) sin theta
        y += (amplitude * (r_plus.real + r_minus.real))[:, None] * cos_theta
        y += (amplitude * (r_minus.imag - r_plus.imag))[:, None] * sin_theta
        e_stop = cmath.exp(1j * (phase_rad + step_rad * stop))
        self._q = p_end * homogeneous + amplitude * (k_plus * e_stop + k_minus * e_stop.conjugate())
        return y

    def set_sinusoid_steady_state(self, amplitude: float, phase_rad: float, step_rad: float) -> None:
        """Put the state on the periodic response to M_act[j] = amplitude cos(phase + step j) at j = 0."""
        k_plus, k_minus, _, _ = self._sinusoid_gains(step_rad)
        e = cmath.exp(1j * phase_rad)
        self._q = amplitude * (k_plus * e + k_minus * e.conjugate())
