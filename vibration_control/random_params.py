"""Settings of the MIMO random controller (:mod:`vibration_control.random_control`) that are its own; the
pre-test, the timing (lead, settling, quiet gap), the level ramp and the abort checks' noise margin are
the controller's, shared with the multi-sine mode (:class:`vibration_control.ControllerParams`)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from paramdoc import documented, param


@documented
@dataclass(frozen=True)
class RandomControllerParams:
    """The random mode's own settings (the same for every platform and run), ``[controller.random]``."""

    frame_s: float = param(
        8.0, "s", "Frame length T_f of the drive's random frames (drive lines every 1 / T_f); fs * frame_s "
        "must be an even whole number. The half-sine window smooths the drive SDM by a kernel of second "
        "moment (1 / (2 T_f))^2, which fills the drive's notch at a shaker mode of half-power bandwidth B by "
        "about 1 + (1 / T_f)^2 / B^2 and mixes the directions there (B = 1-1.6 Hz here): a 0.9 coherence came "
        "out 0.8 at the suspension modes with 2 s frames, and a 0.6 one 0.48 with 4 s frames (0.54-0.66 in "
        "every band with 8 s). A new drive SDM waits for the last frame of the previous one, T_f / 2.",
    )
    segment_s: float = param(
        2.0, "s", "Welch segment T_e of the response estimates (Hann, 50 % overlap): the control lines, every "
        "1 / T_e, at which S_Y is compared with the target and the request corrected (interpolated to the "
        "drive lines). Shorter than the frame: twice the averages in the same time, and the response's "
        "SDM, unlike the drive's, is as smooth as the target. fs * segment_s must be an even whole number.",
    )
    averages_per_update: int = param(
        20, "-", "Welch segments (hop T_e / 2) in each control estimate of S_Y, and in each monitoring window "
        "of the measured segment: a line's scatter is 10 log10(e) sqrt(1.056 / K) = 1.0 dB at K = 20, a "
        "1/6-octave band's far less.",
    )
    memory_updates: int = param(
        8, "-", "The correction gain is 1 / (n + 1) at the n-th update (n = 0, 1, ...: the estimates are "
        "averaged), never below 1 / memory_updates (so a slowly changing shaker is still followed).",
    )
    control_updates: int = param(
        4, "-", "Corrections at the full level before the measured segment (six in all with the ramp: the "
        "correction's own scatter is then that of about 120 averages).",
    )

    def __post_init__(self) -> None:
        for name in ("frame_s", "segment_s"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int | float) or not np.isfinite(v) or v <= 0:
                raise ValueError(f"{name} must be a positive number, got {v!r}")
        for name, low in (("averages_per_update", 2), ("memory_updates", 1), ("control_updates", 0)):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or v < low:
                raise ValueError(f"{name} must be an integer >= {low}, got {v!r}")
