"""``[analysis.design_check]``: the time-domain check of ``bench compare --optimise``.

The optimised design's virtual instrument (the meter alone: tube, drive loop, demodulator) is driven by a
synthetic casing acceleration with the disturbance's PSD, and the RMS Delta-phi it measures is set against
Eq. 29's prediction for the same design. SI units: s, Hz.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from paramdoc import documented, param


@documented
@dataclass(frozen=True)
class DesignCheckParams:
    """The time-domain check of an optimised design (``bench compare --optimise``)."""

    duration_s: float = param(
        300.0, "s",
        "Length of the record after the discarded start. With the 3rd-order 5 Hz low-pass a 60 s record "
        "measures the RMS phase error to about 2 % (one standard deviation; [meter.lowpass]), 300 s to "
        "about 1 % (a few seconds of computing).",
    )
    discard_s: float = param(
        3.0, "s",
        "Start discarded: the shaping filter's ramp-in (numtaps / fs) and the low-pass's and the drive "
        "loop's settling.",
    )
    block_size: int = param(24000, "-", "Samples per block fed to the instrument.")
    numtaps: int = param(
        8191, "-",
        "Length of the FIR that shapes white noise to the disturbance's PSD (odd); its resolution is about "
        "2 fs / numtaps = 6 Hz at 24 kHz, fine for the smooth VC curves.",
    )
    seed: int = param(2024, "-", "Seed of the synthetic casing acceleration.")
    sensor_noise: bool = param(
        False, "",
        "Keep the [meter.sensors] noise in the check. Off by default: Eq. 29 predicts the vibration part "
        "only, and the check is of that part.",
    )

    def __post_init__(self) -> None:
        for name in ("duration_s", "discard_s"):
            v = getattr(self, name)
            if not (isinstance(v, int | float) and math.isfinite(v) and v >= 0):
                raise ValueError(f"{name} must be a finite number >= 0 [s], got {v!r}")
        if not self.duration_s > 0:
            raise ValueError(f"duration_s must be positive, got {self.duration_s}")
        for name, low in (("block_size", 1), ("numtaps", 3), ("seed", 0)):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or v < low:
                raise ValueError(f"{name} must be an integer >= {low}, got {v!r}")
        if self.numtaps % 2 == 0:
            raise ValueError(f"numtaps must be odd, got {self.numtaps}")
        if not isinstance(self.sensor_noise, bool):
            raise ValueError(f"sensor_noise must be a bool, got {self.sensor_noise!r}")
