"""Experiments on a bench that is already up: ``bench run --bench`` and ``bench reproduce --bench``."""

import json
import uuid

import pytest
from bench.cli.main import main
from bench.config import dumps, merge
from bench.lab.executor import run_in_process
from bench.lab.node_executor import NodeExecutor
from bench.runs.setup import campaign_runs, lab_setup
from tests.bench.nodes.test_nodes import short_cfg


@pytest.fixture(scope="module")
def running(tmp_path_factory):
    """A bench started by someone else (as `bench up` would), and its config file."""
    cfg = short_cfg()
    path = tmp_path_factory.mktemp("cfg") / "bench.toml"
    path.write_text(dumps(cfg))
    with NodeExecutor(cfg, f"tr{uuid.uuid4().hex[:6]}") as ex:
        yield ex, cfg, path


def test_bench_run_uses_the_running_bench_and_measures_what_the_in_process_run_does(running, capsys):
    ex, cfg, path = running
    before = {p.name: p.proc.pid for p in ex.launcher.processes}
    assert main(["run", "--bench", ex.bench, "--config", str(path), "--experiment", "table2_2", "--json"]) == 0
    got = json.loads(capsys.readouterr().out)
    setup = lab_setup(cfg)
    local = run_in_process(setup, {r.name: r for r in campaign_runs(setup)}["table2_2"]).estimate
    assert got["delta_phi_rms_rad"] == local.delta_phi_rms_rad  # bit for bit: the same node code and bytes
    assert got["drive_frequency_hz"] == local.drive_frequency_hz
    # The run went to the bench's own processes: none was started or replaced.
    assert {p.name: p.proc.pid for p in ex.launcher.processes} == before


def test_bench_run_on_a_bench_that_is_not_up_fails_naming_it(tmp_path, capsys):
    cfg = short_cfg()
    path = tmp_path / "c.toml"
    path.write_text(dumps(merge(cfg, {"transport": {"ready_timeout_s": 1.0}})))
    assert main(["run", "--bench", "nobodyhome", "--config", str(path), "--experiment", "table2_1"]) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("bench: error: ")
    assert "bench 'nobodyhome'" in err and "bench up --bench nobodyhome" in err


def test_an_unknown_run_name_is_bad_input(capsys):
    assert main(["run", "--in-process", "--experiment", "table9_9"]) == 2
    assert "no run 'table9_9' in the campaign (runs: single_y" in capsys.readouterr().err
