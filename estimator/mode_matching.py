"""Classify identified poles by their measured participation and match them to the nominal modes.

Classification (Section 3.3, Eq. 26). The residue R_n[o, i] of a pole says how much of the mode
output o shows under input i. Inputs have different units (a [m/s^2], alpha [rad/s^2]), so each
residue is weighted by the applied input level, ``P[o, i] = |R_n[o, i]| u_rms[i]``: the mode's share
of output o in the run. A pair counts only if its residue is significant (at least ``min_significance`` standard errors)
and the mode is really in that FRF: its peak contribution is at least ``min_local_share`` of the
modelled FRF at its resonance. A lightly damped mode that is in an FRF dominates it there (peak gain
1 / (2 zeta), 100-500); the residue a weak mode takes up in an FRF dominated by strong modes (their
noise and model error) does not. Each mode type is a block of (outputs, inputs),

* in-plane: y_act or y_cor from a_x, a_z or alpha_Ry (seen through the sensors' in-plane crosstalk);
* coriolis: y_cor from a_y or alpha_Rx (rows 1, 4, 8 of F_dis are non-zero only there);
* actuation: y_act from alpha_Rz.

The types are tried in this order and the pole takes the first whose block's largest P reaches
``min_share`` of the pole's largest P over all pairs; if none does it stays unclassified (its
participation is reported). An order instead of "the largest block wins" because of Eq. 26: the
in-plane inputs excite only the in-plane modes (columns a_x, a_z, alpha_Ry are non-zero only in rows 2,
5, 6), but alpha_Rz excites in-plane and actuation modes alike (rows 2, 3, 6, 7: mode 2's 0.00018 is
larger than mode 3's 0.00013), so whether mode 2 shows more through a_x or through alpha_Rz depends on
the applied levels, while its a_x participation is there at any level.

Matching. Within a type, identified poles and nominal modes are paired by order of frequency: a
monotone alignment (dynamic programming) minimising sum |ln(f_id / f_nom)|, in which a nominal mode
may stay unmatched at the cost ln(1 + max_relative_deviation) and no pair may deviate by more than
that. With as many poles as nominal modes, all within the deviation, this is the plain pairing by order.
The deviation bound is a plausibility check of the pairing, not a search band: the poles themselves
come from the whole analysis band. A nominal mode is not identified (with the reason) when no pole of
its type is left, when its pole is unresolved from a neighbour, or when its type's poles are all too
far; it is never given a neighbour's pole of another type.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from estimator.polymax import PolymaxPole
from paramdoc import documented, param

#: The default type blocks: (type, outputs, inputs).
DEFAULT_TYPES: tuple[tuple[str, tuple[str, ...], tuple[str, ...]], ...] = (
    ("in-plane", ("y_act", "y_cor"), ("a_x", "a_z", "alpha_Ry")),
    ("coriolis", ("y_cor",), ("a_y", "alpha_Rx")),
    ("actuation", ("y_act",), ("alpha_Rz",)),
)


@documented
@dataclass(frozen=True)
class MatchingParams:
    """Settings of the classification of poles and their matching to the nominal modes (config
    ``[estimator.matching]``). The type blocks ``types`` (name, outputs, inputs), tried in order, are
    Section 3.3's (:data:`DEFAULT_TYPES`); they follow from the meter's physics, not from a test."""

    min_share: float = param(
        0.2, "-", "A pole is of the first type whose block's largest weighted residue reaches this fraction "
        "of the pole's largest one.")
    min_significance: float = param(3.0, "-", "Residues smaller than this many standard errors count as zero.")
    min_local_share: float = param(
        0.3, "-", "Pairs where the mode's peak contribution is below this fraction of the modelled FRF at "
        "its resonance count as zero.")
    max_relative_deviation: float = param(
        0.4, "-", "Largest relative difference between a matched pole and its nominal mode: a plausibility "
        "bound of the pairing by order within the type, not a search band. 0.4: the nominal model is "
        "Table 1's model column, up to 15 % above the experiment column (mode 6: 274 / 238 Hz), and an "
        "as-built instrument may lie 12 % below that (ln(274 / 209) = 0.27).")
    types: tuple[tuple[str, tuple[str, ...], tuple[str, ...]], ...] = field(default=DEFAULT_TYPES)

    def __post_init__(self) -> None:
        if not self.types or len({t[0] for t in self.types}) != len(self.types):
            raise ValueError(f"types must be a non-empty tuple of uniquely named blocks, got {self.types!r}")
        for t in self.types:
            if len(t) != 3 or not t[1] or not t[2]:
                raise ValueError(f"each of types must be (name, outputs, inputs) with names, got {t!r}")
        if not (np.isfinite(self.min_share) and 0 < self.min_share <= 1):
            raise ValueError(f"min_share must lie in (0, 1], got {self.min_share!r}")
        if not (np.isfinite(self.min_significance) and self.min_significance >= 0):
            raise ValueError(f"min_significance must be >= 0, got {self.min_significance!r}")
        if not (np.isfinite(self.min_local_share) and 0 <= self.min_local_share <= 1):
            raise ValueError(f"min_local_share must lie in [0, 1], got {self.min_local_share!r}")
        if not (np.isfinite(self.max_relative_deviation) and 0 < self.max_relative_deviation < 1):
            raise ValueError(f"max_relative_deviation must lie in (0, 1), got {self.max_relative_deviation!r}")


@dataclass(frozen=True)
class NominalMode:
    """A mode of the nominal model to be found.

    Parameters
    ----------
    label : str
        E.g. ``"mode 4"``.
    mode_type : str
        One of the :attr:`MatchingParams.types` names.
    frequency_hz : float
        Nominal natural frequency [Hz] (e.g. Table 1).
    """

    label: str
    mode_type: str
    frequency_hz: float


@dataclass(frozen=True, eq=False)
class PoleClass:
    """The classification of one identified pole.

    Attributes
    ----------
    mode_type : str or None
        The first type whose score reaches ``min_share``, None if none does.
    scores : dict of str to float
        Largest weighted residue of each type's block, normalised by the largest over all pairs [-].
    participation : ndarray, shape (n_out, n_in)
        ``|R[o, i]| u_rms[i]`` normalised to a maximum of 1 [-].
    """

    mode_type: str | None
    scores: dict[str, float]
    participation: np.ndarray


@dataclass(frozen=True, eq=False)
class ModeReport:
    """One nominal mode: identified, with its estimates, or not, with the reason.

    Attributes
    ----------
    label, mode_type : str
        As in the :class:`NominalMode`.
    nominal_hz : float
        Nominal frequency [Hz].
    identified : bool
        Whether a pole was matched.
    frequency_hz, damping_ratio, frequency_std_hz, damping_std : float
        The matched pole's f_n [Hz], zeta [-] and their 1-sigma uncertainties (NaN if not identified).
    participation : ndarray (n_out, n_in) or None
        Normalised weighted residues of the matched pole (see :class:`PoleClass`).
    pole_index : int
        Index of the matched pole in the given sequence, -1 if none.
    reason : str
        Why the mode is not identified ("" when it is).
    """

    label: str
    mode_type: str
    nominal_hz: float
    identified: bool
    frequency_hz: float
    damping_ratio: float
    frequency_std_hz: float
    damping_std: float
    participation: np.ndarray | None
    pole_index: int
    reason: str


def classify(residue: np.ndarray, u_rms: np.ndarray, outputs: tuple[str, ...], inputs: tuple[str, ...],
             params: MatchingParams, residue_std: np.ndarray | None = None,
             local_share: np.ndarray | None = None) -> PoleClass:
    """The type of a pole from its residues (n_out, n_in), the inputs' RMS levels [unit_i] and,
    optionally, the residues' standard errors and local shares (see the module docstring)."""
    r = np.asarray(residue)
    u = np.asarray(u_rms, dtype=float)
    if r.shape != (len(outputs), len(inputs)) or u.shape != (len(inputs),):
        raise ValueError(f"residue must be ({len(outputs)}, {len(inputs)}) and u_rms ({len(inputs)},), "
                         f"got {r.shape} and {u.shape}")
    p = np.abs(r) * u[None, :]
    if residue_std is not None:
        p = np.where(np.abs(r) >= params.min_significance * np.asarray(residue_std), p, 0.0)
    if local_share is not None:
        p = np.where(np.asarray(local_share) >= params.min_local_share, p, 0.0)
    top = float(p.max())
    p = p / top if top > 0 else p
    scores = {}
    for name, outs, ins in params.types:
        rows = [outputs.index(o) for o in outs if o in outputs]
        cols = [inputs.index(i) for i in ins if i in inputs]
        scores[name] = float(p[np.ix_(rows, cols)].max()) if rows and cols else 0.0
    chosen = next((name for name, _, _ in params.types if top > 0 and scores[name] >= params.min_share), None)
    return PoleClass(mode_type=chosen, scores=scores, participation=p)


def _align(f_id: np.ndarray, f_nom: np.ndarray, max_dev: float) -> list[int]:
    """For each nominal frequency the index of its pole or -1 (monotone, minimum sum |ln ratio|)."""
    n_p, n_n = f_id.size, f_nom.size
    gap = np.log1p(max_dev)
    cost = np.full((n_n + 1, n_p + 1), np.inf)
    cost[0, :] = 0.0  # leading poles may stay unmatched for free
    back = np.zeros((n_n + 1, n_p + 1), dtype=int)  # 0: skip nominal, 1: skip pole, 2: pair
    for a in range(1, n_n + 1):
        cost[a, 0] = cost[a - 1, 0] + gap
        for b in range(1, n_p + 1):
            opts = [cost[a - 1, b] + gap, cost[a, b - 1]]
            d = abs(np.log(f_id[b - 1] / f_nom[a - 1]))
            opts.append(cost[a - 1, b - 1] + d if d <= gap else np.inf)
            back[a, b] = int(np.argmin(opts))
            cost[a, b] = opts[back[a, b]]
    match = [-1] * n_n
    a, b = n_n, n_p
    while a > 0:
        if b == 0 or back[a, b] == 0:
            a -= 1
        elif back[a, b] == 1:
            b -= 1
        else:
            match[a - 1] = b - 1
            a, b = a - 1, b - 1
    return match


def match_modes(
    poles: tuple[PolymaxPole, ...],
    u_rms: np.ndarray,
    outputs: tuple[str, ...],
    inputs: tuple[str, ...],
    nominal: tuple[NominalMode, ...],
    params: MatchingParams,
) -> tuple[tuple[ModeReport, ...], tuple[PoleClass, ...]]:
    """Classify the identified poles and assign them to the nominal modes.

    Parameters
    ----------
    poles : tuple of PolymaxPole
        Identified poles (e.g. :attr:`PolymaxResult.poles`), residues (n_out, n_in).
    u_rms : ndarray, shape (n_in,)
        RMS level of each input in the run [unit_i] (e.g. :attr:`PeriodicFrf.u_rms`).
    outputs, inputs : tuple of str
        Names of the residue rows (e.g. ``("y_act", "y_cor", "s1", "s2")``) and columns (the casing
        axes ``a_x, a_y, a_z, alpha_Rx, alpha_Ry, alpha_Rz``).
    nominal : tuple of NominalMode
        The modes to find.
    params : MatchingParams
        Type blocks and thresholds.

    Returns
    -------
    reports : tuple of ModeReport
        One per nominal mode, in the given order.
    classes : tuple of PoleClass
        One per identified pole.
    """
    names = [t[0] for t in params.types]
    for m in nominal:
        if m.mode_type not in names:
            raise ValueError(f"nominal mode {m.label!r} has unknown type {m.mode_type!r} (types: {names})")
    classes = tuple(classify(p.residue, u_rms, outputs, inputs, params, p.residue_std, p.local_share)
                    for p in poles)
    reports: dict[int, ModeReport] = {}
    unclassified = [p.frequency_hz for p, c in zip(poles, classes, strict=True) if c.mode_type is None]
    hint = (f"; unclassified poles at {', '.join(f'{f:.2f}' for f in unclassified)} Hz" if unclassified else "")
    for t in names:
        idx_nom = sorted((k for k, m in enumerate(nominal) if m.mode_type == t), key=lambda k: nominal[k].frequency_hz)
        if not idx_nom:
            continue
        idx_pole = sorted((k for k, c in enumerate(classes) if c.mode_type == t), key=lambda k: poles[k].frequency_hz)
        f_id = np.array([poles[k].frequency_hz for k in idx_pole])
        f_nom = np.array([nominal[k].frequency_hz for k in idx_nom])
        match = _align(f_id, f_nom, params.max_relative_deviation)
        for a, k_nom in enumerate(idx_nom):
            m = nominal[k_nom]
            b = match[a]
            if b >= 0 and not poles[idx_pole[b]].unresolved:
                p, c = poles[idx_pole[b]], classes[idx_pole[b]]
                reports[k_nom] = ModeReport(m.label, t, m.frequency_hz, True, p.frequency_hz, p.damping_ratio,
                                            p.frequency_std_hz, p.damping_std, c.participation, idx_pole[b], "")
                continue
            if b >= 0:
                near = [q.frequency_hz for q in poles
                        if q.unresolved and abs(q.frequency_hz - poles[idx_pole[b]].frequency_hz)
                        <= 0.1 * poles[idx_pole[b]].frequency_hz]
                reason = f"two poles within the resolution ({', '.join(f'{f:.2f}' for f in near)} Hz)"
            elif not idx_pole:
                reason = f"no stable pole of type {t} identified"
            else:
                nearest = f_id[np.argmin(np.abs(np.log(f_id / m.frequency_hz)))]
                reason = (f"no stable pole of type {t} left ({len(idx_pole)} identified for {len(idx_nom)} "
                          f"nominal modes; nearest at {nearest:.2f} Hz)")
            reports[k_nom] = ModeReport(m.label, t, m.frequency_hz, False, np.nan, np.nan, np.nan, np.nan,
                                        None, -1, reason + hint)
    return tuple(reports[k] for k in range(len(nominal))), classes
