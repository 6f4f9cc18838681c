"""The ``[site]`` section: ``bench site``'s analysis, low-pass trade-off, input checks and ``--verify`` run."""

from __future__ import annotations

import math
from dataclasses import dataclass

from bench.readers.params import ClipParams
from estimator.filter_tradeoff import FilterTradeoffParams
from estimator.site_assessment import SiteParams
from paramdoc import documented, param, table


@documented
@dataclass(frozen=True)
class SiteVerifyParams:
    """``bench site --verify``: the virtual instrument driven with the recorded casing accelerations."""

    background_s: float = param(
        30.0, "s",
        "Length of a second run with no casing motion that measures the instrument's own Delta-phi noise "
        "(sensor noise); its variance is subtracted from the driven run's, as a lab subtracts a background.",
    )
    block_samples: int = param(24000, "samples", "Block size the instrument is driven with (results do not depend on it).")

    def __post_init__(self) -> None:
        if not (math.isfinite(self.background_s) and self.background_s > 0):
            raise ValueError(f"background_s must be positive [s], got {self.background_s!r}")
        if not (isinstance(self.block_samples, int) and self.block_samples >= 1):
            raise ValueError(f"block_samples must be a positive integer, got {self.block_samples!r}")


@documented
@dataclass(frozen=True)
class SiteSectionParams:
    """Site assessment from recordings, PSD files or VC curves (``bench site``).

    SI units; frequencies in Hz. The meter model, its low-pass filter and Eq. 29's settings come from
    [model], [meter.lowpass] and [analysis.phase_error].
    """

    analysis: SiteParams = table(SiteParams)
    tradeoff: FilterTradeoffParams = table(FilterTradeoffParams)
    clipping: ClipParams = table(ClipParams)
    verify: SiteVerifyParams = table(SiteVerifyParams)
