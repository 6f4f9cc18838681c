"""Rigid combination of single-axis accelerometers into the six casing accelerations at the meter origin (Eq. 30).

A rigid casing moving with small amplitude has, at a point r from the origin O, the acceleration
a_P = a_O + alpha x r (the centripetal term omega x (omega x r) is second order in the motion and
dropped, as in Eq. 30). An accelerometer at r with sensitive axis n (unit vector) reads::

    s = n . a_P = n . a_O + (r x n) . alpha,      i.e. s = [n, r x n] . a0

with a0 = [a_x, a_y, a_z, alpha_Rx, alpha_Ry, alpha_Rz] in :data:`meter.modal.CASING_AXES` order. Several
sensors stack these rows into A (n_s, 6). Shifting the origin (Section 5.1: the meter's model origin is
not where the sensors were mounted) only changes r = p_sensor - p_origin.

Fewer than six directions: the directions the sensors determine are ``measured``; every other direction is
an *assumption*, zero or a stated multiple of a measured one (a0[d] = factor * a0[source]). With E (6, k)
mapping the k measured directions to all six, s = A E x and x = pinv(A E) s (least squares when there are
more sensors than unknowns), so a0 = E pinv(A E) s = M s with one (6, n_s) matrix M, stateless and
therefore block-size invariant.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from meter.modal import CASING_AXES

#: Relative singular-value threshold below which the sensors do not determine the measured directions.
RANK_RTOL = 1e-9


def sensor_row(direction, position_m) -> np.ndarray:
    """The row [n, r x n] (6,) of one accelerometer with axis ``direction`` at ``position_m`` [m] from O.

    ``direction`` is normalised; the units of the row are 1 (translations) and m (rotations).
    """
    n = np.asarray(direction, dtype=float)
    r = np.asarray(position_m, dtype=float)
    if n.shape != (3,) or r.shape != (3,) or not (np.all(np.isfinite(n)) and np.all(np.isfinite(r))):
        raise ValueError(f"direction and position must be finite 3-vectors, got {n!r} and {r!r}")
    norm = np.linalg.norm(n)
    if norm == 0:
        raise ValueError("direction must not be the zero vector")
    n = n / norm
    return np.concatenate([n, np.cross(r, n)])


@dataclass(frozen=True)
class Assumption:
    """A casing direction not measured: ``factor`` times direction ``source`` (``source=None``: zero).

    The factor's unit follows the pair: 1 between two translations or two rotations, 1/m from a
    translation to a rotation, m from a rotation to a translation.
    """

    direction: str
    source: str | None = None
    factor: float = 0.0

    def describe(self) -> str:
        if self.source is None or self.factor == 0:
            return f"{self.direction} = 0 (not measured)"
        return f"{self.direction} = {self.factor:g} x {self.source} (not measured)"


@dataclass(frozen=True)
class RigidCombination:
    """a0 (6, n) = matrix (6, n_s) @ sensor readings (n_s, n) [m/s^2, rad/s^2].

    Attributes
    ----------
    matrix : (6, n_s) array
    measured : tuple of str
        Directions solved from the sensors.
    assumptions : tuple of Assumption
        The other directions.
    residual_dof : int
        Sensors minus measured directions (> 0: a least-squares fit).
    """

    matrix: np.ndarray
    measured: tuple[str, ...]
    assumptions: tuple[Assumption, ...]
    residual_dof: int

    def process(self, readings: np.ndarray) -> np.ndarray:
        """Casing accelerations (6, n) from the sensor accelerations (n_s, n) [m/s^2]."""
        x = np.asarray(readings, dtype=float)
        if x.ndim != 2 or x.shape[0] != self.matrix.shape[1]:
            raise ValueError(f"readings must have shape ({self.matrix.shape[1]}, n), got {x.shape}")
        return self.matrix @ x


def _axis(name: str) -> int:
    if name not in CASING_AXES:
        raise ValueError(f"unknown casing direction {name!r}; known: {', '.join(CASING_AXES)}")
    return CASING_AXES.index(name)


def default_measured(rows: np.ndarray) -> tuple[str, ...]:
    """The directions a set of sensor rows determines without assumptions: all six when A has rank 6,
    otherwise the translations the sensor axes touch (rotations then need a stated assumption or are 0)."""
    a = np.atleast_2d(np.asarray(rows, dtype=float))
    s = np.linalg.svd(a, compute_uv=False)
    if s.size >= 6 and s[5] > RANK_RTOL * s[0]:
        return CASING_AXES
    return tuple(CASING_AXES[i] for i in range(3) if np.any(np.abs(a[:, i]) > RANK_RTOL))


def rigid_combination(
    rows,
    measured: Sequence[str] | None = None,
    assumptions: Mapping[str, tuple[str, float]] | None = None,
) -> RigidCombination:
    """The matrix M of a0 = M s (module docstring).

    Parameters
    ----------
    rows : (n_s, 6) array
        :func:`sensor_row` of each sensor, about the meter origin.
    measured : sequence of str, optional
        Directions to solve for; default :func:`default_measured`.
    assumptions : mapping, optional
        direction -> (source direction, factor) for directions not measured; a direction neither measured
        nor assumed is zero. Sources must be measured.

    Raises
    ------
    ValueError
        When the sensors do not determine the measured directions (rank deficient), or a direction is both
        measured and assumed, or an assumption's source is not measured.
    """
    a = np.atleast_2d(np.asarray(rows, dtype=float))
    if a.ndim != 2 or a.shape[1] != 6 or a.shape[0] < 1:
        raise ValueError(f"rows must have shape (n_sensors, 6), got {a.shape}")
    meas = tuple(default_measured(a) if measured is None else measured)
    if not meas:
        raise ValueError("no casing direction is measured: the sensor axes touch none of x, y, z")
    for d in meas:
        _axis(d)
    if len(set(meas)) != len(meas):
        raise ValueError(f"measured directions repeat: {meas}")
    assumed = dict(assumptions or {})
    e = np.zeros((6, len(meas)))
    for k, d in enumerate(meas):
        e[_axis(d), k] = 1.0
    out: list[Assumption] = []
    for d in CASING_AXES:
        if d in meas:
            if d in assumed:
                raise ValueError(f"direction {d} is both measured and assumed")
            continue
        source, factor = assumed.pop(d, (None, 0.0))
        if source is not None:
            if source not in meas:
                raise ValueError(f"assumption {d} = {factor} x {source}: {source} is not measured")
            if not np.isfinite(factor):
                raise ValueError(f"assumption {d}: factor must be finite, got {factor}")
            e[_axis(d)] = float(factor) * e[_axis(source)]
        out.append(Assumption(d, source, float(factor) if source is not None else 0.0))
    if assumed:
        raise ValueError(f"unknown direction(s) in the assumptions: {sorted(assumed)}")
    ae = a @ e
    s = np.linalg.svd(ae, compute_uv=False)
    if s.size < len(meas) or s[-1] <= RANK_RTOL * max(s[0], 1e-300):
        raise ValueError(
            f"{a.shape[0]} sensor(s) do not determine the directions {', '.join(meas)} "
            "(rank deficient: add sensors, move them apart, or assume some directions)"
        )
    return RigidCombination(matrix=e @ np.linalg.pinv(ae), measured=meas, assumptions=tuple(out),
                            residual_dof=a.shape[0] - len(meas))
