"""Config overrides that keep drive-on runs short in tests that are not about Table 2's numbers.

By default a drive-on run spends 8 s finding its resonance (the drive's sweep start-up) and 3 s settling,
and Table 2's multi-sine has a 19 s period, so a Table 2 run lasts at least 30 s. With these overrides:
a 1 s chirp record, 0.5 s settling and 0.5 Hz lines from 5 Hz (2 s period), no minimum record for the
noise-limited RMS (``rms_uncertainty = 0``: the runs last what the test asks); the quick controller of tests/bench/short_schedules.py for the controlled Table 2 runs.
"""

from tests.bench.short_schedules import QUICK_CONTROLLER

QUICK_DRIVE_ON = {"experiments": {"table2": {"period_s": 2.0, "f_min_hz": 5.0, "rms_uncertainty": 0.0}}, "controller": QUICK_CONTROLLER,
                  "meter": {"drive": {"sweep_time_s": 0.5, "ring_time_s": 0.5, "settle_time_s": 0.5}}}


def with_quick_drive_on(short: dict) -> dict:
    """``short`` (a partial config tree) with :data:`QUICK_DRIVE_ON` merged under it (``short`` wins)."""

    def deep(a: dict, b: dict) -> dict:
        out = dict(a)
        for k, v in b.items():
            out[k] = deep(out[k], v) if isinstance(v, dict) and isinstance(out.get(k), dict) else v
        return out

    return deep(QUICK_DRIVE_ON, short)
