"""Parameters of the recording readers' checks (plain values, so the config can hold them)."""

from __future__ import annotations

from dataclasses import dataclass

from paramdoc import documented, param


@documented
@dataclass(frozen=True)
class ClipParams:
    """The clipping check of site recordings (``[site.clipping]``).

    A clipped channel shows flat tops: runs of equal samples at its extreme value. A channel with a
    known full scale (the map's ``full_scale_v``, or 1.0 for audio) is clipped where it reaches
    ``full_scale_fraction`` of it for ``run_samples`` samples in a row; otherwise where ``min_runs``
    separate runs of ``run_samples`` identical samples sit at the record's largest |value| (a sine's
    quantised crest repeats too, but at the rail only a clipped signal returns again and again). Limit of
    that heuristic: a steady pure tone recorded with few bits repeats the same crest code every period and
    is reported as clipped; give the channel's full_scale_v to make the check exact.
    """

    run_samples: int = param(3, "samples", "Length of a flat top that counts as clipped (>= 2).")
    min_runs: int = param(3, "-", "Flat tops at the record's extreme needed when the full scale is unknown.")
    full_scale_fraction: float = param(0.999, "-", "Level, as a fraction of a known full scale, of a clipped sample.")

    def __post_init__(self) -> None:
        if not (isinstance(self.run_samples, int) and self.run_samples >= 2):
            raise ValueError(f"run_samples must be an integer >= 2, got {self.run_samples!r}")
        if not (isinstance(self.min_runs, int) and self.min_runs >= 1):
            raise ValueError(f"min_runs must be an integer >= 1, got {self.min_runs!r}")
        if not (0 < self.full_scale_fraction <= 1):
            raise ValueError(f"full_scale_fraction must be in (0, 1], got {self.full_scale_fraction!r}")
