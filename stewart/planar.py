"""A nonlinear planar (y-z) platform in pymunk, to cross-check the linear model and run in-plane tests.

The rigid platform moves in the vertical y-z plane (y, z, theta_x) on axial spring-dampers
(``pymunk.DampedSpring``) whose far ends ride on a kinematic floor body; geometry is exact (large
strokes: legs turn with the platform, springs act along their current axes). Gravity is left out, as
in the linear model.

Planar projection of the 3-D legs. The in-plane part of leg i's Jacobian row is
``[u_y, u_z, (p x u)_x] = s_i [n_y, n_z, p_y n_z - p_z n_y]`` with ``s_i = |(u_y, u_z)|`` and
``n_i = (u_y, u_z) / s_i``: exactly a planar spring along n_i, anchored at the projected top joint
(p_y, p_z) and at the projected base joint (b_y, b_z), with stiffness ``k_i s_i^2`` and damping
``c_i s_i^2``. Its coil force is ``s_i f_i`` (the in-plane component of the leg force). The planar leg
set therefore has exactly the (y, z, theta_x) block of the 3-D stiffness and damping matrices, and the
body the same block of the mass matrix (mass, centre of mass (c_y, c_z), I_xx about it), so the
frequencies agree with :func:`stewart.geometry.in_plane_modes`. Legs whose projections coincide (the
mirror pairs of a symmetric layout) are merged into one spring. For a layout mirror-symmetric about the
y-z plane (:func:`stewart.geometry.out_of_plane_coupling` = 0) that block is the full model's in-plane
part; otherwise the planar model is the 3-D platform with x, theta_y, theta_z held.

Inputs in x, theta_y, theta_z must be zero (a ValueError otherwise); outputs there are zero.
Pymunk axes: X = y, Y = z, and its counter-clockwise angle is theta_x.
"""

from __future__ import annotations

import numpy as np
import pymunk
from scipy import signal

from stewart.geometry import (
    IN_PLANE,
    attachment_points,
    force_to_legs,
    jacobian,
    leg_vectors,
)
from stewart.linear import OUTPUT_BLOCKS, PlatformBlock, _currents, check_inputs, current_to_force_command
from stewart.params import PlatformParams

#: Projected legs shorter than this fraction of the longest contribute nothing and are dropped.
MIN_PROJECTION = 1e-9
#: Projected legs whose anchors agree to this distance [m] are merged into one spring.
MERGE_TOL_M = 1e-12
#: pymunk solver iterations per step (springs only; the damping impulse is refined per iteration).
SOLVER_ITERATIONS = 10

OUT_OF_PLANE: tuple[int, int, int] = (0, 4, 5)
#: PlatformBlock attribute of each output block of :data:`stewart.linear.OUTPUT_BLOCKS`.
_BLOCK_FIELDS = {"platform": "platform_acceleration", "casing": "casing_acceleration", "legs": "leg_acceleration",
                 "elongation": "leg_elongation", "coil_force": "coil_force"}


def planar_legs(params: PlatformParams) -> list[dict]:
    """The equivalent planar leg set (see module docstring).

    Returns a list of dicts with ``top`` and ``base`` anchors (y, z) [m], ``stiffness`` [N/m],
    ``damping`` [N s/m] and ``weights`` (6,): the planar coil force is ``weights @ f_legs``.
    """
    base, top = attachment_points(params.legs)
    u, _ = leg_vectors(params.legs)
    s = np.hypot(u[:, 1], u[:, 2])
    legs: list[dict] = []
    for i in range(6):
        if s[i] < MIN_PROJECTION * s.max():
            continue
        t, b = top[i, 1:], base[i, 1:]
        for leg in legs:
            if np.all(np.abs(leg["top"] - t) < MERGE_TOL_M) and np.all(np.abs(leg["base"] - b) < MERGE_TOL_M):
                break
        else:
            leg = {"top": t, "base": b, "stiffness": 0.0, "damping": 0.0, "weights": np.zeros(6)}
            legs.append(leg)
        leg["stiffness"] += params.legs.stiffness_n_m[i] * s[i] ** 2
        leg["damping"] += params.legs.damping_n_s_m[i] * s[i] ** 2
        leg["weights"][i] += s[i]
    return legs


class PymunkPlanarPlatform:
    """Nonlinear planar platform with the :class:`stewart.linear.LinearPlatform` ``process`` contract.

    One pymunk step per sample (dt = 1/fs); accelerations are velocity differences over the step, the
    force command and floor acceleration held over it. Outputs: platform acceleration at P and casing
    acceleration at the meter origin O (exact rigid-body kinematics, centripetal terms included) in
    rows y, z, theta_x; leg accelerations and elongations from them through the 3-D Jacobian
    (linearised); the 3-D coil forces.

    Parameters
    ----------
    params : PlatformParams
    fs_hz : float
        Sample rate = step rate [Hz].
    """

    def __init__(self, params: PlatformParams, fs_hz: float) -> None:
        if not (isinstance(fs_hz, int | float) and np.isfinite(fs_hz) and fs_hz > 0):
            raise ValueError(f"fs_hz must be a positive number, got {fs_hz!r}")
        self.params = params
        self.fs_hz = float(fs_hz)
        self._dt = 1.0 / self.fs_hz
        self._jac = jacobian(params.legs)
        self._rt = force_to_legs(params.legs)
        self.legs = planar_legs(params)
        self._weights = np.array([leg["weights"] for leg in self.legs])  # (n_planar, 6)
        tau = params.coil.time_constant_s
        if tau > 0:
            p = np.exp(-self._dt / tau)
            self._coil_ba = ([0.0, 1.0 - p], [1.0, -p])  # exact ZOH of 1 / (tau s + 1)
        else:
            self._coil_ba = None
        self.origin_yz = (float(params.meter_origin_m[1]), float(params.meter_origin_m[2]))
        self.reset()

    def _build_space(self) -> None:
        p = self.params
        self.space = pymunk.Space()
        self.space.iterations = SOLVER_ITERATIONS
        self.space.gravity = (0.0, 0.0)
        self.floor = pymunk.Body(body_type=pymunk.Body.KINEMATIC)
        self.body = pymunk.Body(p.mass_kg, float(p.inertia_kg_m2[0, 0]))
        self.body.center_of_gravity = (float(p.com_m[1]), float(p.com_m[2]))
        self.body.position = (0.0, 0.0)  # setting the centre of gravity keeps it in place, moving the origin
        self.space.add(self.floor, self.body)
        self._coil_now = [0.0] * len(self.legs)
        self.springs = []
        for j, leg in enumerate(self.legs):
            rest = float(np.linalg.norm(leg["top"] - leg["base"]))
            spring = pymunk.DampedSpring(
                self.floor, self.body, tuple(leg["base"]), tuple(leg["top"]), rest, leg["stiffness"], leg["damping"]
            )
            k = leg["stiffness"]

            def force(_spring, dist, j=j, k=k, rest=rest):
                return k * (rest - dist) + self._coil_now[j]

            spring.force_func = force
            self.space.add(spring)
            self.springs.append(spring)

    def reset(self) -> None:
        """Back to rest at sample 0."""
        self._build_space()
        self.first_sample = 0
        self._coil_zi = np.zeros((6, 1))
        self._floor_velocity = [0.0, 0.0, 0.0]  # floor's (v_y, v_z, omega_x) at the current sample

    def set_state(self, x_rel_m: np.ndarray, v_rel_m_s: np.ndarray | None = None) -> None:
        """Start from an in-plane displacement/velocity (6,) relative to the (still) floor."""
        x = np.asarray(x_rel_m, dtype=float)
        v = np.zeros(6) if v_rel_m_s is None else np.asarray(v_rel_m_s, dtype=float)
        if np.any(x[list(OUT_OF_PLANE)] != 0) or np.any(v[list(OUT_OF_PLANE)] != 0):
            raise ValueError("the planar pymunk platform has no x, theta_y, theta_z motion")
        self.body.position = (x[1], x[2])
        self.body.angle = x[3]
        # velocity of the centre of gravity from the velocity of P and the angular velocity
        cog = self.body.local_to_world(self.body.center_of_gravity) - self.body.position
        self.body.velocity = (v[1] - v[3] * cog.y, v[2] + v[3] * cog.x)
        self.body.angular_velocity = v[3]

    def _coil_forces(self, force_cmd: np.ndarray) -> np.ndarray:
        f_cmd = self._rt @ force_cmd
        if self._coil_ba is None:
            return f_cmd
        f, self._coil_zi = signal.lfilter(*self._coil_ba, f_cmd, axis=1, zi=self._coil_zi)
        return f

    def process_currents(self, current_cmd: np.ndarray, floor_acc: np.ndarray | None = None) -> PlatformBlock:
        """Advance by one block driven by coil current commands (6, n) [A]; see
        :meth:`stewart.linear.LinearPlatform.process_currents`."""
        f = current_to_force_command(self.params) @ _currents(current_cmd)
        # Planar currents map back to out-of-plane components at rounding level only: those are zero.
        oop = list(OUT_OF_PLANE)
        tiny = np.abs(f[oop]) <= 1e-9 * (np.max(np.abs(f)) if f.size else 0.0)
        f[oop] = np.where(tiny, 0.0, f[oop])
        return self.process(f, floor_acc)

    def process_currents_selected(self, current_cmd: np.ndarray, floor_acc: np.ndarray | None = None,
                                  outputs: tuple[str, ...] = OUTPUT_BLOCKS) -> dict[str, np.ndarray]:
        """:meth:`process_currents`' ``outputs`` blocks by name (see
        :meth:`stewart.linear.LinearPlatform.process_currents_selected`)."""
        block = self.process_currents(current_cmd, floor_acc)
        return {name: getattr(block, _BLOCK_FIELDS[name]) for name in outputs}

    def process(self, force_cmd: np.ndarray, floor_acc: np.ndarray | None = None) -> PlatformBlock:
        """Advance by one block; see :meth:`stewart.linear.LinearPlatform.process`."""
        f_in, a_f = check_inputs(force_cmd, floor_acc)
        oop = list(OUT_OF_PLANE)
        if np.any(f_in[oop] != 0) or np.any(a_f[oop] != 0):
            raise ValueError("the pymunk backend is planar (y, z, theta_x): inputs in x, theta_y, theta_z must be zero")
        n = f_in.shape[1]
        f_legs = self._coil_forces(f_in)
        planar = (self._weights @ f_legs).T.tolist()  # (n, n_planar)
        ay, az, aa = a_f[1].tolist(), a_f[2].tolist(), a_f[3].tolist()
        body, floor, space, dt, coil = self.body, self.floor, self.space, self._dt, self._coil_now
        o = self.origin_yz
        vf = self._floor_velocity
        out = np.empty((n, 11))  # vP(2), w, vO(2) after step; x_rel(3) before; vP, w, vO before -> diff
        vp0 = body.velocity_at_local_point((0.0, 0.0))
        vo0 = body.velocity_at_local_point(o)
        w0 = body.angular_velocity
        for k in range(n):
            coil[:] = planar[k]
            # the floor moves over the step with its mean velocity, so its displacement is that of the
            # held acceleration exactly (v dt + a dt^2 / 2)
            floor.velocity = (vf[0] + 0.5 * ay[k] * dt, vf[1] + 0.5 * az[k] * dt)
            floor.angular_velocity = vf[2] + 0.5 * aa[k] * dt
            vf[0] += ay[k] * dt
            vf[1] += az[k] * dt
            vf[2] += aa[k] * dt
            pos, fpos = body.position, floor.position
            rel = (pos.x - fpos.x, pos.y - fpos.y, body.angle - floor.angle)
            space.step(dt)
            vp1 = body.velocity_at_local_point((0.0, 0.0))
            vo1 = body.velocity_at_local_point(o)
            w1 = body.angular_velocity
            out[k] = (vp1.x - vp0.x, vp1.y - vp0.y, w1 - w0, vo1.x - vo0.x, vo1.y - vo0.y, *rel, 0.0, 0.0, 0.0)
            vp0, vo0, w0 = vp1, vo1, w1
        acc = np.zeros((6, n))
        acc[1], acc[2], acc[3] = out[:, 0] / dt, out[:, 1] / dt, out[:, 2] / dt
        casing = np.zeros((6, n))
        casing[1], casing[2], casing[3] = out[:, 3] / dt, out[:, 4] / dt, acc[3]
        x_rel = np.zeros((6, n))
        x_rel[list(IN_PLANE)] = out[:, 5:8].T
        block = PlatformBlock(
            first_sample=self.first_sample,
            fs_hz=self.fs_hz,
            platform_acceleration=acc,
            casing_acceleration=casing,
            leg_acceleration=self._jac @ acc,
            leg_elongation=self._jac @ x_rel,
            coil_force=f_legs,
        )
        self.first_sample += n
        return block

