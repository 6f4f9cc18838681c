"""The executor's side of the run protocol that needs no processes: when it asks the nodes' run status,
how it starts a run's nodes, and the nodes' cached run setup."""

import pytest

from bench.config import ConfigError, load_config
from bench.lab.executor import InProcessExecutor, next_status_in
from bench.nodes.common import parse_run_request, setup_payload, stream_rates
from bench.runs.setup import campaign_runs, lab_setup


@pytest.mark.parametrize(("samples", "n_total", "elapsed_s", "want_s"), [
    (0, 1000, 1.0, 0.05),       # no progress yet: the shortest interval
    (1000, 1000, 1.0, 0.05),    # every sample in: the nodes are finishing
    (500, 1000, 1.0, 0.5),      # 1 s left at 500 samples/s: half of it, at the ceiling
    (900, 1000, 1.0, 0.05556),  # 0.111 s left: half of it
    (990, 1000, 1.0, 0.05),     # 0.0101 s left: the floor
    (10, 1000, 1.0, 0.5),       # 99 s left: the ceiling
])
def test_next_status_comes_after_half_the_time_left_within_the_bounds(samples, n_total, elapsed_s, want_s):
    assert next_status_in(samples, n_total, elapsed_s, 0.05, 0.5) == pytest.approx(want_s, abs=1e-5)


def test_start_run_setup_is_built_once_per_config_duration_and_block():
    cfg = load_config()
    setup = lab_setup(cfg, 10.0)
    spec = campaign_runs(setup)[0]
    rates = stream_rates(cfg)
    a = parse_run_request(setup_payload("r1", setup, spec), rates)
    b = parse_run_request(setup_payload("r2", setup, spec), rates)
    assert a.setup is b.setup and a.run_id == "r1" and b.run_id == "r2"
    other = parse_run_request(setup_payload("r3", lab_setup(cfg, 12.0), spec), rates)
    assert other.setup is not a.setup and other.setup.duration_s == 12.0
    bad = {**setup_payload("r4", setup, spec), "config_toml": "[experiments\n"}
    with pytest.raises(ConfigError, match="config_toml is not valid TOML"):
        parse_run_request(bad, rates)


def test_call_each_answers_by_node_in_process():
    cfg = load_config()
    with InProcessExecutor(cfg) as ex:
        replies = ex.call_each(("estimator", "meter"), "run_status", {}, 1.0, "r")
    assert set(replies) == {"estimator", "meter"}
    assert all(r["run"] is None for r in replies.values())
