"""Choose the platform simulator by ``PlatformParams.backend``."""

from __future__ import annotations

from stewart.linear import LinearPlatform
from stewart.params import PlatformParams


def make_platform(params: PlatformParams, fs_hz: float):
    """``LinearPlatform`` for ``backend = "linear"``, ``PymunkPlanarPlatform`` for ``"pymunk"``.

    Both have ``process(force_cmd (6, n), floor_acc (6, n) | None) -> PlatformBlock``,
    ``process_currents(current_cmd (6, n) [A], floor_acc)`` (the coils' input), ``reset()`` and
    ``set_state(x_rel_m, v_rel_m_s)``; pymunk (imported only here) takes in-plane inputs only.
    """
    if params.backend == "pymunk":
        from stewart.planar import PymunkPlanarPlatform

        return PymunkPlanarPlatform(params, fs_hz)
    return LinearPlatform(params, fs_hz)
