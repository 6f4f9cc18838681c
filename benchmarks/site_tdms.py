"""Benchmark: ``bench site`` on a 2 GB TDMS recording (8 channels at 24 kHz), peak memory and throughput.

Writes a TDMS file of ``--gb`` GB (float64, 8 accelerometer channels at 24 kHz, ~22 min per 2 GB: band-
limited floor vibration seen by eight single-axis sensors, written in 10 s segments as a DAQ does) and its
channel map into a temporary folder under /tmp, then runs, each in a fresh child process:

1. the baseline: a plain chunked read of the same file with npTDMS (``TdmsFile.open`` and
   ``read_data(offset, length)`` per channel, the chunk size ``bench site`` uses), touching every sample;
2. ``bench site FILE --map MAP --out DIR`` (the command's own code path, ``bench.cli.main.main``).

Prints for each the wall and CPU time, the throughput in MB/s of file bytes, the child's peak RSS
(``resource.getrusage(RUSAGE_SELF).ru_maxrss``, which includes the interpreter and its imports), and the
throughput ratio site / plain read. The file is deleted at the end. The baseline runs first, so both
read the file from the page cache if it fits (the figure is then CPU, not disk).

Run: ``python benchmarks/site_tdms.py [--gb 2.0]``.
"""

from __future__ import annotations

import argparse
import json
import resource
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

FS_HZ = 24000.0
N_CHANNELS = 8
SEGMENT_S = 10.0
RSS_LIMIT_MIB = 500.0
#: (name, axis, position [m]) of the eight sensors; the meter origin is at (0, 0, 0.02).
SENSORS = (
    ("ai0", "x", (0.0, 0.15, 0.0)), ("ai1", "x", (0.0, -0.15, 0.0)), ("ai2", "y", (0.15, 0.0, 0.0)),
    ("ai3", "y", (-0.15, 0.0, 0.05)), ("ai4", "z", (0.15, 0.0, 0.0)), ("ai5", "z", (-0.15, 0.1, 0.0)),
    ("ai6", "z", (0.0, -0.15, 0.0)), ("ai7", "y", (0.0, 0.0, 0.1)),
)
ORIGIN = (0.0, 0.0, 0.02)
SENSITIVITY_V = 0.1


def write_recording(path: Path, gb: float, seed: int = 1) -> int:
    """Write the TDMS file; returns its size [bytes]."""
    from nptdms import ChannelObject, TdmsWriter
    from scipy import signal

    from estimator.rigid_body import sensor_row

    axes = {"x": (1, 0, 0), "y": (0, 1, 0), "z": (0, 0, 1)}
    rows = np.array([sensor_row(axes[a], np.subtract(p, ORIGIN)) for _, a, p in SENSORS])
    n_seg = int(round(SEGMENT_S * FS_HZ))
    n_total = int(gb * 1e9 / (8 * N_CHANNELS))
    rng = np.random.default_rng(seed)
    sos = np.vstack([signal.butter(2, [3.0, 400.0], btype="band", fs=FS_HZ, output="sos"),
                     signal.tf2sos(*signal.iirpeak(30.0, 8.0, fs=FS_HZ))])
    zi = np.zeros((sos.shape[0], 3, 2))
    mix = np.array([[0.5, 0.2, 0.0], [1.0, 0.0, 0.3], [0.7, -0.3, 0.0], [2.0, 0.0, 0.0], [0.0, 0.5, 0.0],
                    [0.0, 0.0, -1.0]]) * 0.01
    with TdmsWriter(str(path)) as w:
        for k0 in range(0, n_total, n_seg):
            n = min(n_seg, n_total - k0)
            src, zi = signal.sosfilt(sos, rng.standard_normal((3, n)), axis=1, zi=zi)
            v = SENSITIVITY_V * (rows @ (mix @ src))
            w.write_segment([ChannelObject("daq", name, v[i], properties={"wf_increment": 1.0 / FS_HZ,
                                                                          "unit_string": "V"})
                             for i, (name, _, _) in enumerate(SENSORS)])
    return path.stat().st_size


def write_map(path: Path) -> None:
    lines = [f"origin_m = {list(ORIGIN)}"]
    for name, axis, pos in SENSORS:
        lines += ["", "[[channel]]", f'name = "{name}"', f'direction = "{axis}"',
                  f"sensitivity_v_per_m_s2 = {SENSITIVITY_V}", f"position_m = {list(map(float, pos))}"]
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")


def child_plain_read(path: Path) -> dict:
    """The baseline: every sample of every channel read in chunks, nothing else."""
    from nptdms import TdmsFile

    from bench.readers.casing_stream import CHUNK_SAMPLES

    total = 0.0
    with TdmsFile.open(str(path)) as f:
        chans = [c for g in f.groups() for c in g.channels()]
        n = len(chans[0])
        for start in range(0, n, CHUNK_SAMPLES):
            k = min(CHUNK_SAMPLES, n - start)
            block = np.vstack([c.read_data(start, k) for c in chans])
            total += float(block[:, -1].sum())  # touch the data
    return {"checksum": total}


def child_site(path: Path, map_path: Path, out: Path) -> dict:
    from bench.cli.main import main

    status = main(["site", str(path), "--map", str(map_path), "--out", str(out)])
    return {"status": status, "site": json.loads((out / "site.json").read_text()) if status == 0 else None}


def run_child(*args: str) -> dict:
    t = time.perf_counter()
    p = subprocess.run([sys.executable, __file__, "--child", *args], capture_output=True, text=True, check=False)
    wall = time.perf_counter() - t
    if p.returncode != 0:
        raise SystemExit(f"child {args[0]} failed ({p.returncode}): {p.stderr.strip()[-2000:]}")
    result = json.loads(p.stdout.strip().splitlines()[-1])
    result["wall_s"] = wall
    return result


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--gb", type=float, default=2.0, help="File size [GB] (default 2.0).")
    ap.add_argument("--child", nargs="+", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.child:
        t_cpu = time.process_time()
        mode, *paths = args.child
        res = child_plain_read(Path(paths[0])) if mode == "plain" else child_site(*map(Path, paths))
        res["cpu_s"] = time.process_time() - t_cpu
        res["peak_rss_mib"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
        print(json.dumps(res, default=str))
        return
    tmp = Path(tempfile.mkdtemp(prefix="bench-site-tdms-", dir="/tmp"))
    try:
        rec, cmap = tmp / "site.tdms", tmp / "map.toml"
        t = time.perf_counter()
        size = write_recording(rec, args.gb)
        write_map(cmap)
        mb = size / 1e6
        print(f"wrote {rec}: {mb:.0f} MB, {N_CHANNELS} channels at {FS_HZ:g} Hz, "
              f"{size / (8 * N_CHANNELS * FS_HZ):.0f} s, in {time.perf_counter() - t:.1f} s")
        plain = run_child("plain", str(rec))
        site = run_child("site", str(rec), str(cmap), str(tmp / "out"))
        for name, r in (("plain chunked read (baseline)", plain), ("bench site", site)):
            print(f"{name}: {r['wall_s']:.1f} s wall, {r['cpu_s']:.1f} s CPU, {mb / r['wall_s']:.1f} MB/s, "
                  f"peak RSS {r['peak_rss_mib']:.0f} MiB")
        s = site["site"]
        print(f"bench site result: rms phase error {s['rms_phase_error_rad']:.4g} rad, rms flow error "
              f"{s['rms_flow_error_g_per_h']:.4g} g/h, {s['recording']['welch_averages']} Welch averages, "
              f"{s.get('over_time', {}).get('windows', 0)} time windows")
        print(f"throughput ratio bench site / plain read: {plain['wall_s'] / site['wall_s']:.3f} "
              f"(wall; CPU {plain['cpu_s'] / site['cpu_s']:.3f})")
        print(f"peak RSS of bench site: {site['peak_rss_mib']:.0f} MiB "
              f"({'below' if site['peak_rss_mib'] < RSS_LIMIT_MIB else 'ABOVE'} the {RSS_LIMIT_MIB:.0f} MiB limit)")
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    main()
