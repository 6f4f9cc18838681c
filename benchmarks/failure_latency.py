"""How long ``bench reproduce`` takes to report a failed process, end to end (issue 8, part 5).

::

    python benchmarks/failure_latency.py TARGET SIGNAL [--after S]

Starts ``bench reproduce --duration 5 --quiet`` (through the node processes), waits ``--after`` seconds
after the bench's processes appear, sends SIGNAL to the process whose command line contains TARGET
(``estimator``, ``meter``, ``platform``, ``bench.transport.router``), and prints every stderr line with
its time after the signal, and the exit. Examples: ``estimator SIGSTOP`` (hung), ``meter SIGKILL``,
``bench.transport.router SIGKILL``.
"""

import argparse
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

BENCH = Path(sys.executable).with_name("bench")


def find(bench_pid: int, target: str) -> int | None:
    for e in os.listdir("/proc"):
        if e.isdigit():
            try:
                cmd = open(f"/proc/{e}/cmdline").read()
            except OSError:
                continue
            if f"repro-{bench_pid}" in cmd and target in cmd:
                return int(e)
    return None


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("target")
    ap.add_argument("signal")
    ap.add_argument("--after", type=float, default=8.5)
    ap.add_argument("--out", default="/tmp/failure-latency")
    args = ap.parse_args()
    sig = getattr(signal, args.signal)
    p = subprocess.Popen([str(BENCH), "reproduce", "--duration", "5", "--out", args.out, "--quiet"],
                         stderr=subprocess.PIPE, stdout=subprocess.DEVNULL, text=True)
    lines = []

    def read() -> None:
        for line in p.stderr:
            lines.append((time.monotonic(), line.rstrip()))

    threading.Thread(target=read, daemon=True).start()
    while find(p.pid, args.target) is None:
        if p.poll() is not None:
            print("bench reproduce ended before the target appeared")
            return 1
        time.sleep(0.1)
    time.sleep(args.after)
    pid = find(p.pid, args.target)
    if pid is None:
        print("the target is gone (campaign over?)")
        return 1
    os.kill(pid, sig)
    t_sig = time.monotonic()
    p.wait(120)
    t_end = time.monotonic()
    for t, line in lines:
        print(f"+{t - t_sig:6.2f} s  {line[:200]}")
    print(f"exit status {p.returncode} at +{t_end - t_sig:.2f} s")
    try:
        os.kill(pid, signal.SIGCONT)
    except ProcessLookupError:
        pass
    return 0


if __name__ == "__main__":
    sys.exit(main())
