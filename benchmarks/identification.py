"""Benchmark of Table 1's modal identification over a seeded family of as-built instruments.

For each instrument (every natural frequency within +-12 % of Table 1's experiment column, every
damping ratio in 0.001-0.005, :func:`bench.lab.instrument_family.draw_instruments`) the campaign's
broadband run goes through the in-process bench, then pLSCF + LSFD + mode matching (Table 1). Prints,
per run length, the worst and median relative error over all modes and instruments of the frequency and
the damping ratio (a mode not identified counts as an infinite error and is counted apart), and the wall
time per run (run + identification).

Run lengths: ``20`` and ``60`` s use the schedules of
:data:`~bench.lab.instrument_family.SHORT_SCHEDULES` (17.5 s and 56 s: whole periods of 7
realisations); ``default`` is the campaign's own broadband run (216 s).

Run: ``OPENBLAS_NUM_THREADS=1 python benchmarks/identification.py [--instruments 20] [--lengths 20 60]``.
"""

from __future__ import annotations

import argparse

import numpy as np

from bench.config import load_config, merge
from bench.lab.instrument_family import SHORT_SCHEDULES, draw_instruments, identify_instrument
from bench.runs.models import nominal_model
from meter import paper_data

SEED = 2026


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--instruments", type=int, default=20)
    ap.add_argument("--lengths", nargs="+", default=["20", "60"], help="20, 60 and/or default")
    ap.add_argument("--fem", action="store_true", help="hardware_model = fem, around the FEM's frequencies")
    args = ap.parse_args(argv)
    cfg = load_config()
    base = paper_data.TABLE1_EXPERIMENT_HZ
    if args.fem:
        cfg = merge(cfg, {"meter": {"hardware_model": "fem"}})
        base = nominal_model(cfg, "fem").frequencies_hz
    family = draw_instruments(base, args.instruments, SEED)
    print(f"{args.instruments} instruments (seed {SEED}), hardware {cfg['meter']['hardware_model']}")
    print(f"{'length':>8} {'run [s]':>8} {'f worst %':>10} {'f median %':>11} {'zeta worst %':>13} "
          f"{'zeta median %':>14} {'not id.':>8} {'wall/run [s]':>13}  worst mode")
    for length in args.lengths:
        schedule = None if length == "default" else SHORT_SCHEDULES[int(length)]
        f_err, z_err, walls, worst = [], [], [], (0.0, "")
        for k, (f, zeta) in enumerate(family):
            out = identify_instrument(cfg, f, zeta, schedule)
            f_err.append(out["f_err"])
            z_err.append(out["zeta_err"])
            walls.append(out["wall_s"])
            run_s = out["run_s"]
            fin = np.where(np.isfinite(out["f_err"]), out["f_err"], -1.0)  # worst among the identified
            m = int(np.argmax(fin))
            if fin[m] > worst[0]:
                worst = (fin[m], f"instrument {k} mode {m + 1}")
        fe, ze = np.concatenate(f_err), np.concatenate(z_err)
        ok = np.isfinite(fe)
        print(f"{length:>8} {run_s:>8g} {100 * fe[ok].max():>10.4f} {100 * np.median(fe[ok]):>11.4f} "
              f"{100 * ze[ok].max():>13.2f} {100 * np.median(ze[ok]):>14.2f} {int((~ok).sum()):>8} "
              f"{np.mean(walls):>13.1f}  {worst[1]}", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
