"""``bench up`` supervises its bench: a node that dies is restarted once, a second death stops it all."""

import os
import re
import signal
import subprocess
import sys
import threading
import time
import uuid

import pytest

from bench.config import dumps
from tests.bench.nodes.test_nodes import short_cfg

HANG_GUARD_S = 120.0  # only against a hang: every wait below is for an event


class Lines:
    """The lines a process writes to one pipe, collected on a thread; wait for one that matches."""

    def __init__(self, pipe):
        self.lines: list[str] = []
        self._cond = threading.Condition()
        threading.Thread(target=self._read, args=(pipe,), daemon=True).start()

    def _read(self, pipe) -> None:
        for raw in pipe:
            with self._cond:
                self.lines.append(raw.decode(errors="replace").rstrip("\n"))
                self._cond.notify_all()
        with self._cond:
            self.lines.append("<eof>")
            self._cond.notify_all()

    def wait_for(self, pattern: str) -> re.Match:
        rx = re.compile(pattern)
        deadline = time.monotonic() + HANG_GUARD_S
        with self._cond:
            while True:
                for line in self.lines:
                    m = rx.search(line)
                    if m:
                        return m
                if "<eof>" in self.lines or time.monotonic() > deadline:
                    raise AssertionError(f"no line matching {pattern!r} in {self.lines}")
                self._cond.wait(1.0)


@pytest.fixture
def up(tmp_path):
    cfg_path = tmp_path / "bench.toml"
    cfg_path.write_text(dumps(short_cfg()))
    proc = subprocess.Popen([sys.executable, "-m", "bench.cli.main", "up", "--bench", f"tu{uuid.uuid4().hex[:6]}",
                             "--config", str(cfg_path), "--log-dir", str(tmp_path / "logs")],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, start_new_session=True)
    out, err = Lines(proc.stdout), Lines(proc.stderr)
    try:
        yield proc, out, err
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGINT)
            try:
                proc.wait(30)
            except subprocess.TimeoutExpired:
                os.killpg(proc.pid, signal.SIGKILL)
                proc.wait()


def test_a_dead_node_is_restarted_once_then_the_bench_stops_with_one_line(up):
    proc, out, err = up
    pid = int(out.wait_for(r"meter \(pid (\d+)\)").group(1))
    out.wait_for("stop with Ctrl-C")
    os.kill(pid, signal.SIGKILL)
    again = err.wait_for(r"node 'meter' exited with status -9.*; restarted once \(pid (\d+)\)")
    os.kill(int(again.group(1)), signal.SIGKILL)
    assert proc.wait(HANG_GUARD_S) == 1
    err.wait_for("<eof>")
    errors = [line for line in err.lines if line.startswith("bench: error:")]
    assert len(errors) == 1 and "node 'meter' exited with status -9" in errors[0] and "again" in errors[0]
    assert not any("Traceback" in line for line in err.lines + out.lines)
