"""What a controlled random run must reach: a 6x6 spectral density matrix of casing accelerations.

The target ``S_T(f)`` (Underwood's MIMO random control; Rattlesnake's "random vibration" environment)
is built from a test specification (:class:`vibration_control.spec.ControlSpec`): its diagonal are the
per-direction breakpoint PSDs ``G_i(f)``, and its off-diagonal terms follow from optional coherences and
phases between pairs of directions (default: uncorrelated),

    S_T,ij(f) = sqrt(gamma_ij^2 G_i(f) G_j(f)) exp(j phi_ij),  S_T,ji = conj(S_T,ij),

``gamma_ij^2`` the ordinary coherence ``|S_ij|^2 / (S_ii S_jj)`` in [0, 1] and ``phi_ij`` the phase of
direction i relative to j (``S = E[Y Y^H]``, so ``S_ij = E[Y_i conj(Y_j)]``). Not every set of pairwise
coherences is realisable (three directions cannot all be fully coherent with arbitrary phases): the
matrix must be positive semi-definite at every line, which :meth:`RandomProgram.target_sdm` checks.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from vibration_control.spec import DIRECTIONS, ControlSpec


@dataclass(frozen=True)
class Coherence:
    """A specified coherence between two directions, the same at every frequency of both targets.

    Attributes
    ----------
    a, b : str
        Direction names (:data:`vibration_control.spec.DIRECTIONS`), different.
    coherence : float
        Ordinary coherence ``gamma_ab^2 = |S_ab|^2 / (S_aa S_bb)`` in [0, 1] [-].
    phase_deg : float
        Phase of a relative to b, ``arg S_ab`` [deg].
    """

    a: str
    b: str
    coherence: float
    phase_deg: float = 0.0

    def __post_init__(self) -> None:
        for name in ("a", "b"):
            if getattr(self, name) not in DIRECTIONS:
                raise ValueError(f"coherence direction {name} must be one of {', '.join(DIRECTIONS)}, "
                                 f"got {getattr(self, name)!r}")
        if self.a == self.b:
            raise ValueError(f"a coherence needs two different directions, got {self.a!r} twice")
        for name in ("coherence", "phase_deg"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int | float) or not np.isfinite(v):
                raise ValueError(f"{name} must be a finite number, got {v!r}")
        if not 0.0 <= self.coherence <= 1.0:
            raise ValueError(f"coherence must lie in [0, 1], got {self.coherence!r}")

    @property
    def indices(self) -> tuple[int, int]:
        return DIRECTIONS.index(self.a), DIRECTIONS.index(self.b)


@dataclass(frozen=True, eq=False)
class RandomProgram:
    """A controlled random run: the target SDM, and how long the drive is held once converged.

    The controller (:class:`vibration_control.random_control.RandomController`) evaluates the target on
    its own frame's line grid; the program holds no grid.

    Attributes
    ----------
    spec : ControlSpec
        Per-direction target PSDs, tolerance and abort bands, RMS limits, control band.
    measured_s : float
        Length of the measured segment, at least one frame [s]; rounded up to whole frame hops.
    seed : int
        Seed of the drive's random frames.
    coherences : tuple of Coherence
        Specified coherences and phases between pairs of directions; the others are uncorrelated.
    controlled : tuple of str
        The directions with a target (default all six). The others' target is zero: the controller asks
        for no motion there (their drive is zero in casing space) and does not judge them, as a
        single-axis test leaves its cross axes to the fixture.
    """

    spec: ControlSpec
    measured_s: float
    seed: int
    coherences: tuple[Coherence, ...] = ()
    controlled: tuple[str, ...] = DIRECTIONS
    kind: str = "random"

    def __post_init__(self) -> None:
        if not isinstance(self.spec, ControlSpec):
            raise ValueError(f"spec must be a ControlSpec, got {type(self.spec).__name__}")
        v = self.measured_s
        if isinstance(v, bool) or not isinstance(v, int | float) or not np.isfinite(v) or v <= 0:
            raise ValueError(f"measured_s must be a positive number, got {v!r}")
        if isinstance(self.seed, bool) or not isinstance(self.seed, int | np.integer) or self.seed < 0:
            raise ValueError(f"seed must be an integer >= 0, got {self.seed!r}")
        coh = tuple(self.coherences)
        if not all(isinstance(c, Coherence) for c in coh):
            raise ValueError("coherences must be Coherence entries")
        pairs = [tuple(sorted(c.indices)) for c in coh]
        if len(set(pairs)) != len(pairs):
            raise ValueError("a pair of directions has more than one coherence")
        object.__setattr__(self, "coherences", coh)
        ctl = tuple(self.controlled)
        if not ctl or any(d not in DIRECTIONS for d in ctl) or len(set(ctl)) != len(ctl):
            raise ValueError(f"controlled must name distinct directions among {', '.join(DIRECTIONS)}, got {ctl!r}")
        object.__setattr__(self, "controlled", tuple(d for d in DIRECTIONS if d in ctl))
        for c in coh:
            if c.a not in ctl or c.b not in ctl:
                raise ValueError(f"the coherence {c.a}-{c.b} names a direction that is not controlled")

    @property
    def mask(self) -> np.ndarray:
        """Which directions are controlled (6,) bool."""
        return np.array([d in self.controlled for d in DIRECTIONS])

    @property
    def band_hz(self) -> tuple[float, float]:
        """Lowest and highest breakpoint of the controlled directions [Hz]: where the target may be non-zero."""
        dirs = [d for d, m in zip(self.spec.directions, self.mask, strict=True) if m]
        return min(d.frequencies_hz[0] for d in dirs), max(d.frequencies_hz[-1] for d in dirs)

    def target_sdm(self, f_hz: np.ndarray) -> np.ndarray:
        """The full-level target ``S_T`` (n, 6, 6) at ``f_hz`` [unit_i unit_j / Hz], Hermitian, checked PSD.

        Raises ``ValueError`` (naming the first offending frequency) where the specified coherences make
        the matrix indefinite.
        """
        f = np.asarray(f_hz, dtype=float)
        g = self.spec.psd(f) * self.mask[:, None]  # (6, n)
        s = np.zeros((f.size, len(DIRECTIONS), len(DIRECTIONS)), dtype=complex)
        idx = np.arange(len(DIRECTIONS))
        s[:, idx, idx] = g.T
        for c in self.coherences:
            i, j = c.indices
            s[:, i, j] = np.sqrt(c.coherence * g[i] * g[j]) * np.exp(1j * np.deg2rad(c.phase_deg))
            s[:, j, i] = np.conj(s[:, i, j])
        if self.coherences:
            # scale-free check: the coherence matrix D^-1/2 S D^-1/2 of the directions present at each line
            d = np.sqrt(np.where(g.T > 0, g.T, 1.0))
            low = np.linalg.eigvalsh(s / (d[:, :, None] * d[:, None, :]))[:, 0]
            bad = np.flatnonzero(low < -1e-9)
            if bad.size:
                raise ValueError(f"the specified coherences are not realisable at {f[bad[0]]:g} Hz: the target "
                                 f"spectral density matrix is not positive semi-definite (eigenvalue "
                                 f"{low[bad[0]]:.3g} of its coherence matrix)")
        return s


def random_program(spec: ControlSpec, measured_s: float, seed: int, coherences: tuple[Coherence, ...] = (),
                   controlled: tuple[str, ...] = DIRECTIONS) -> RandomProgram:
    """A controlled random run to ``spec`` held ``measured_s`` seconds (see :class:`RandomProgram`)."""
    return RandomProgram(spec, float(measured_s), int(seed), tuple(coherences), tuple(controlled))
