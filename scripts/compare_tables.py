"""Compare the tables of two ``bench reproduce`` output folders number by number.

``python scripts/compare_tables.py REF_DIR NEW_DIR [--rtol 1e-12]`` prints the largest relative difference
of every numeric field of table1.json and table2.json and exits 1 if any exceeds ``--rtol``.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path


def _walk(a, b, path: str, out: list[tuple[str, float]]) -> None:
    if isinstance(a, dict):
        for k in a:
            _walk(a[k], b.get(k) if isinstance(b, dict) else None, f"{path}.{k}", out)
    elif isinstance(a, list):
        for i, (x, y) in enumerate(zip(a, b or [], strict=False)):
            _walk(x, y, f"{path}[{i}]", out)
    elif isinstance(a, int | float) and not isinstance(a, bool):
        if not isinstance(b, int | float):
            out.append((path, math.inf))
        else:
            scale = max(abs(a), abs(b))
            out.append((path, 0.0 if scale == 0 else abs(a - b) / scale))


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("ref", type=Path)
    ap.add_argument("new", type=Path)
    ap.add_argument("--rtol", type=float, default=1e-12)
    args = ap.parse_args()
    worst = 0.0
    for name in ("table1.json", "table2.json"):
        diffs: list[tuple[str, float]] = []
        _walk(json.loads((args.ref / name).read_text()), json.loads((args.new / name).read_text()), name, diffs)
        where, d = max(diffs, key=lambda t: t[1])
        print(f"{name}: {len(diffs)} numbers, largest relative difference {d:.3g} ({where})")
        worst = max(worst, d)
    return 0 if worst <= args.rtol else 1


if __name__ == "__main__":
    sys.exit(main())
