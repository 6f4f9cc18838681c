"""Design optimisation: minimise the RMS flow error (Eq. 29 / S) over design parameters under constraints.

The paper closes with "optimise the performance by shaping their respective transfer functions"; here
the shaping is done by the design parameters (for ``bench compare --optimise``, FEM geometry and tube
parameters). The optimiser is :func:`scipy.optimize.differential_evolution` (bounded, global: the mode
order and types of a tube change with its geometry, so the objective is not smooth everywhere) with one
:class:`scipy.optimize.NonlinearConstraint` of slacks that must be >= 0:

* the drive frequency f3 stays in a band: f3 - f_lo >= 0 and f_hi - f3 >= 0;
* the flow sensitivity is large enough: |S| - S_min >= 0 (a meter with a tiny S needs a tiny phase noise);
* no other mode lies within a distance of the drive frequency: min_i |f_i - f3| - d_min >= 0 (a mode
  next to f3 couples into the drive loop and into the demodulator's pass band).

The evolution's best member is then polished by a local SLSQP search (kept only if feasible and better).
The design evaluation is the caller's (a callable x -> :class:`DesignPoint`), so the optimiser is pure and
testable on cheap objectives. Each x is evaluated once (cached): objective and constraints share it. A
design that cannot be built (the callable raises ``ValueError``) is infeasible.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np
from scipy import optimize

from paramdoc import documented, param

#: Slack given to a design that cannot be built (every constraint violated by this much).
UNBUILDABLE_SLACK = -1e6

#: Names of the constraint slacks, in the order of :func:`constraint_slacks`.
CONSTRAINT_NAMES: tuple[str, ...] = ("drive_above_band_low", "drive_below_band_high", "sensitivity", "mode_distance")


@documented
@dataclass(frozen=True)
class OptimiseParams:
    """Constraints and settings of ``bench compare --optimise`` (``[analysis.optimise]``)."""

    drive_band_hz: np.ndarray = param(
        [80.0, 95.0], "Hz",
        "Band [f_lo, f_hi] the drive frequency f3 must stay in (the paper's meter: 87 Hz; the drive "
        "electronics and the filters are tuned to it).",
    )
    min_sensitivity_rad_s_per_kg: float = param(
        150.0, "rad s/kg",
        "Lowest |S| (Eq. 20) accepted: the default FEM has 214, the paper's reduced model 2631 (Eq. 11's "
        "flow unit read as g/h).",
    )
    min_mode_distance_hz: float = param(
        10.0, "Hz", "No mode other than the drive mode closer than this to the drive frequency f3."
    )
    population_size: int = param(8, "-", "differential_evolution popsize (members = this x number of parameters).")
    max_generations: int = param(25, "-", "differential_evolution maxiter.")
    tolerance: float = param(1e-3, "-", "differential_evolution tol (relative spread of the population's errors).")
    polish: bool = param(True, "", "Polish the best member with a local constrained search (SLSQP).")
    seed: int = param(11, "-", "Seed of the evolution.")
    active_fraction: float = param(
        0.01, "-",
        "A constraint is reported active when its slack is below this fraction of its scale (the band width, "
        "S_min, d_min).",
    )

    def __post_init__(self) -> None:
        band = np.asarray(self.drive_band_hz, dtype=float)
        if band.shape != (2,) or not np.all(np.isfinite(band)) or not 0 < band[0] < band[1]:
            raise ValueError(f"drive_band_hz must be [f_lo, f_hi] with 0 < f_lo < f_hi, got {self.drive_band_hz!r}")
        object.__setattr__(self, "drive_band_hz", band)
        for name in ("min_sensitivity_rad_s_per_kg", "min_mode_distance_hz"):
            v = getattr(self, name)
            if not (np.isfinite(v) and v >= 0):
                raise ValueError(f"{name} must be >= 0, got {v}")
        for name in ("population_size", "max_generations"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or v < 1:
                raise ValueError(f"{name} must be an integer >= 1, got {v!r}")
        if isinstance(self.seed, bool) or not isinstance(self.seed, int) or self.seed < 0:
            raise ValueError(f"seed must be an integer >= 0, got {self.seed!r}")
        for name in ("tolerance", "active_fraction"):
            v = getattr(self, name)
            if not (np.isfinite(v) and v > 0):
                raise ValueError(f"{name} must be positive, got {v}")
        if not isinstance(self.polish, bool):
            raise ValueError(f"polish must be a bool, got {self.polish!r}")


@dataclass(frozen=True)
class DesignPoint:
    """What the optimiser needs of one design.

    Attributes
    ----------
    flow_error_kg_s : float
        RMS flow error (the objective) [kg/s].
    f3_hz : float
        Drive frequency [Hz].
    sensitivity_rad_s_per_kg : float
        S (Eq. 20) [rad s/kg].
    frequencies_hz : (n,) array
        All natural frequencies [Hz].
    drive_index : int
        Index of the drive mode in ``frequencies_hz``.
    """

    flow_error_kg_s: float
    f3_hz: float
    sensitivity_rad_s_per_kg: float
    frequencies_hz: np.ndarray
    drive_index: int


def constraint_slacks(point: DesignPoint, params: OptimiseParams) -> np.ndarray:
    """The four slacks of :data:`CONSTRAINT_NAMES` (>= 0: satisfied) [Hz, Hz, rad s/kg, Hz]."""
    lo, hi = params.drive_band_hz
    others = np.delete(np.asarray(point.frequencies_hz, dtype=float), point.drive_index)
    distance = float(np.min(np.abs(others - point.f3_hz))) if others.size else float("inf")
    return np.array([
        point.f3_hz - lo,
        hi - point.f3_hz,
        abs(point.sensitivity_rad_s_per_kg) - params.min_sensitivity_rad_s_per_kg,
        distance - params.min_mode_distance_hz,
    ])


def _scales(params: OptimiseParams) -> np.ndarray:
    band = float(np.diff(params.drive_band_hz)[0])
    return np.array([band, band, max(params.min_sensitivity_rad_s_per_kg, 1e-12),
                     max(params.min_mode_distance_hz, 1e-12)])


@dataclass(frozen=True)
class OptimisationResult:
    """The outcome of :func:`optimise_design`.

    Attributes
    ----------
    names : tuple of str
        Parameter names, in the order of ``x``.
    x : (p,) array
        The optimum.
    point : DesignPoint
        The optimum's design.
    slacks : dict
        Constraint slacks at the optimum (>= 0: satisfied).
    active : tuple of str
        Constraints whose slack is within ``active_fraction`` of their scale.
    feasible : bool
        Every slack >= 0 at the optimum.
    reference_x, reference : (p,) array and DesignPoint, or None
        The starting design (e.g. the default), if given and buildable.
    reference_slacks : dict or None
    evaluations : int
        Number of distinct designs evaluated.
    message : str
        The optimiser's own message.
    """

    names: tuple[str, ...]
    x: np.ndarray
    point: DesignPoint
    slacks: dict[str, float]
    active: tuple[str, ...]
    feasible: bool
    reference_x: np.ndarray | None
    reference: DesignPoint | None
    reference_slacks: dict[str, float] | None
    evaluations: int
    message: str
    history: list[float] = field(default_factory=list, repr=False)

    @property
    def error_reduction(self) -> float:
        """1 - flow error(optimum) / flow error(reference) [-]; NaN without a reference."""
        if self.reference is None:
            return float("nan")
        return float(1.0 - self.point.flow_error_kg_s / self.reference.flow_error_kg_s)


def optimise_design(
    evaluate: Callable[[np.ndarray], DesignPoint],
    names: Sequence[str],
    bounds: Sequence[tuple[float, float]],
    params: OptimiseParams,
    x0: Sequence[float] | None = None,
) -> OptimisationResult:
    """Minimise ``evaluate(x).flow_error_kg_s`` over the box ``bounds`` under the constraints of ``params``.

    Parameters
    ----------
    evaluate : callable
        x (p,) -> DesignPoint; raises ValueError for a design that cannot be built.
    names : sequence of str
        One name per parameter (for the report).
    bounds : sequence of (lo, hi)
        Box bounds, lo < hi.
    params : OptimiseParams
    x0 : (p,) array, optional
        A starting design (e.g. the default), placed in the initial population and evaluated as the
        reference of the error reduction. Outside the bounds it is only the reference.
    """
    names = tuple(names)
    b = np.asarray(bounds, dtype=float)
    if b.ndim != 2 or b.shape[1] != 2 or b.shape[0] != len(names) or b.shape[0] == 0:
        raise ValueError(f"need one (lo, hi) bound per parameter name; got {b.shape} for {len(names)} names")
    if not np.all(np.isfinite(b)) or np.any(b[:, 0] >= b[:, 1]):
        raise ValueError(f"every bound must be finite with lo < hi, got {b.tolist()}")
    cache: dict[tuple[float, ...], DesignPoint | None] = {}
    history: list[float] = []

    def point(x: np.ndarray) -> DesignPoint | None:
        key = tuple(float(v) for v in x)
        if key not in cache:
            try:
                cache[key] = evaluate(np.array(key))
            except ValueError:
                cache[key] = None
        return cache[key]

    def objective(x: np.ndarray) -> float:
        p = point(x)
        if p is None or not np.isfinite(p.flow_error_kg_s):
            return float("inf")
        history.append(p.flow_error_kg_s)
        return p.flow_error_kg_s

    def slacks(x: np.ndarray) -> np.ndarray:
        p = point(x)
        return np.full(len(CONSTRAINT_NAMES), UNBUILDABLE_SLACK) if p is None else constraint_slacks(p, params)

    ref_x = None if x0 is None else np.asarray(x0, dtype=float)
    ref = None if ref_x is None else point(ref_x)
    inside = ref_x is not None and bool(np.all((ref_x >= b[:, 0]) & (ref_x <= b[:, 1])))
    res = optimize.differential_evolution(
        objective, b, constraints=(optimize.NonlinearConstraint(slacks, 0.0, np.inf),),
        popsize=params.population_size, maxiter=params.max_generations, tol=params.tolerance,
        seed=params.seed, polish=False, x0=ref_x if inside and ref is not None else None,
        updating="deferred", init="sobol",
    )
    x = np.asarray(res.x, dtype=float)
    best = point(x)
    if best is None:
        raise ValueError("the optimiser found no design that can be built within the bounds")
    message = str(res.message)
    if params.polish:
        x, message = _polish(objective, slacks, x, b, message)
        best = point(x)
        assert best is not None
    s = constraint_slacks(best, params)
    active = tuple(n for n, v, sc in zip(CONSTRAINT_NAMES, s, _scales(params), strict=True)
                   if abs(v) <= params.active_fraction * sc)
    return OptimisationResult(
        names=names, x=x, point=best, slacks=dict(zip(CONSTRAINT_NAMES, s.tolist(), strict=True)), active=active,
        feasible=bool(np.all(s >= 0)), reference_x=ref_x, reference=ref,
        reference_slacks=None if ref is None else dict(zip(CONSTRAINT_NAMES, constraint_slacks(ref, params).tolist(),
                                                           strict=True)),
        evaluations=len(cache), message=message, history=history,
    )


def _polish(objective, slacks, x: np.ndarray, bounds: np.ndarray, message: str) -> tuple[np.ndarray, str]:
    """A local SLSQP search from the evolution's best member; kept only if it stays feasible and is better.

    Done here rather than by differential_evolution's own polish: a local step may land on a design that
    cannot be built (objective inf), which scipy's trust-constr polish does not survive.
    """
    try:
        with np.errstate(invalid="ignore", over="ignore"):
            loc = optimize.minimize(objective, x, method="SLSQP", bounds=bounds,
                                    constraints=({"type": "ineq", "fun": slacks},))
    except (ValueError, ArithmeticError, np.linalg.LinAlgError):
        return x, message + "; polish failed"
    xp = np.clip(np.asarray(loc.x, dtype=float), bounds[:, 0], bounds[:, 1])
    if np.all(np.isfinite(xp)) and np.all(slacks(xp) >= 0) and objective(xp) < objective(x):
        return xp, message + "; polished (SLSQP)"
    return x, message + "; polish kept the evolution's best"
