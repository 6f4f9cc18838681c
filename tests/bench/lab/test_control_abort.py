"""A controlled run that crosses an abort limit: the controller stops it, the executor fails it with the
controller's message, the CLI exits 1 with one line naming the direction and the band, no table."""

import subprocess
import sys
import uuid
from pathlib import Path

import pytest

from bench.config import dumps, load_config, merge
from bench.lab.executor import RunAborted, run_in_process
from bench.lab.node_executor import NodeExecutor
from bench.runs.setup import campaign_runs, lab_setup
from tests.bench.nodes.test_nodes import short_cfg
from tests.bench.short_schedules import BROADBAND_9S, QUICK_CONTROLLER

#: theta_y's bands must stay within +-0.02 dB of the target: the first measured period (before any
#: correction, the drive from the pre-test's FRF alone) is further off than that.
NARROW = {"theta_y": {"tolerance_db": 0.01, "abort_db": 0.02}}
ABORTING = {"experiments": {"duration_s": 1.5, "discard_s": 0.25, "broadband": {**BROADBAND_9S, "control": NARROW}},
            "estimator": {"welch": {"segment_length": 4800}}, "controller": QUICK_CONTROLLER}


def test_in_process_the_abort_fails_the_run_with_the_controllers_message():
    cfg = merge(load_config(), ABORTING)
    setup = lab_setup(cfg)
    spec = next(r for r in campaign_runs(setup) if r.name == "broadband")
    with pytest.raises(RunAborted, match=r"^controller: abort: theta_y, 1/6-octave band [0-9.]+-[0-9.]+ Hz at "):
        run_in_process(setup, spec)


def test_through_the_nodes_the_abort_fails_the_run_and_the_next_run_succeeds():
    cfg = short_cfg(**ABORTING)
    setup = lab_setup(cfg)
    runs = {r.name: r for r in campaign_runs(setup)}
    with NodeExecutor(cfg, f"tab{uuid.uuid4().hex[:6]}") as ex:
        with pytest.raises(RunAborted, match=r"^controller: abort: theta_y, 1/6-octave band .* abort limit"):
            ex(setup, runs["broadband"])
        status = ex.call("controller", "run_status", {}, ex.params.query_timeout_s, "")["run"]
        assert status["state"] == "error" and status["error"].startswith("controller: abort: theta_y")
        # The controller stopped at its first measured period: the platform got no drive beyond it.
        platform = ex.call("platform", "run_status", {}, ex.params.query_timeout_s, "")["run"]
        assert platform["samples"] < status["n_total"]
        assert ex(setup, runs["single_y"]).n_samples == int(round(1.5 * setup.fs_hz))  # the bench still works


def test_bench_reproduce_exits_1_naming_direction_and_band_and_writes_no_table(tmp_path):
    config = tmp_path / "abort.toml"
    config.write_text(dumps(ABORTING))
    out = tmp_path / "out"
    bench = Path(sys.executable).parent / "bench"
    proc = subprocess.run([str(bench), "reproduce", "--in-process", "--out", str(out), "--config", str(config),
                           "--duration", "1.5"], capture_output=True, text=True, timeout=600)
    assert proc.returncode == 1, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert lines[-1].startswith("bench: error: controller: abort: theta_y, 1/6-octave band "), proc.stderr
    assert "Traceback" not in proc.stderr
    assert not list(out.glob("table*")) and not (out / "report.md").exists()
