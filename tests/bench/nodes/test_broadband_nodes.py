"""The broadband run through the node processes: the periodic FRF (``estimator/result`` part "frf")
equals the in-process one bit for bit, and the run has its controller's schedule's length (the closed
loop through the controller node gives the drive the in-process loop gives)."""

import uuid

import numpy as np

from bench.lab.executor import run_in_process
from bench.lab.node_executor import NodeExecutor
from bench.runs.setup import campaign_runs, lab_setup
from tests.bench.nodes.test_nodes import assert_same_result, short_cfg

from tests.bench.short_schedules import BROADBAND_9S, CONTROLLED_BROADBAND_S, QUICK_CONTROLLER


def test_broadband_frf_through_nodes_equals_in_process():
    cfg = short_cfg(experiments={"broadband": BROADBAND_9S}, controller=QUICK_CONTROLLER)
    setup = lab_setup(cfg)
    spec = next(r for r in campaign_runs(setup) if r.name == "broadband")
    with NodeExecutor(cfg, f"tbb{uuid.uuid4().hex[:6]}") as ex:
        nodes = ex(setup, spec)
    local = run_in_process(setup, spec)
    assert nodes.duration_s == local.duration_s == CONTROLLED_BROADBAND_S and nodes.n_samples == 504000
    assert_same_result(nodes, local)
    assert nodes.control == local.control and nodes.control["accuracy"]["within_tolerance"]
    assert nodes.control["schedule"]["measurement"] == 288000  # 9 s pre-test, 0.5 s gap, 2 x 1.25 s updates
    a, b = nodes.estimate.frf, local.estimate.frf
    for name in ("f_hz", "H", "sigma_noise", "u_rms", "condition"):
        assert np.array_equal(getattr(a, name), getattr(b, name)), name
    assert np.array_equal(a.sigma_total, b.sigma_total, equal_nan=True)
