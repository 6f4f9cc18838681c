"""Config overrides that keep drive-on runs short in tests that are not about Table 2's numbers.

By default a drive-on run spends 8 s finding its resonance (the drive's sweep start-up) and 3 s settling,
and Table 2's multi-sine has a 19 s period, so a Table 2 run lasts at least 30 s. With these overrides:
a 1 s chirp record, 0.5 s settling and 1 Hz lines (1 s period): 2.5 s.
"""

QUICK_DRIVE_ON = {"experiments": {"table2": {"period_s": 1.0}},
                  "meter": {"drive": {"sweep_time_s": 0.5, "ring_time_s": 0.5, "settle_time_s": 0.5}}}


def with_quick_drive_on(short: dict) -> dict:
    """``short`` (a partial config tree) with :data:`QUICK_DRIVE_ON` merged under it (``short`` wins)."""

    def deep(a: dict, b: dict) -> dict:
        out = dict(a)
        for k, v in b.items():
            out[k] = deep(out[k], v) if isinstance(v, dict) and isinstance(out.get(k), dict) else v
        return out

    return deep(QUICK_DRIVE_ON, short)
