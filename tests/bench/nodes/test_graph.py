"""The dataflow graph: its invariants, the docs generated from it, and the nodes following it."""

from pathlib import Path

import pytest

from bench.config import load_config, merge
from bench.lab.executor import InProcessExecutor, RunIncomplete, check_complete
from bench.nodes import graph as g
from bench.nodes import topics_doc
from bench.nodes.common import START_ORDER, stream_rates
from bench.runs.setup import campaign_runs, lab_setup
from tests.bench.quick import with_quick_drive_on

DOC = Path(__file__).resolve().parents[3] / "docs" / "topics.md"
SHORT = with_quick_drive_on({"experiments": {"duration_s": 1.5, "discard_s": 0.25},
                                      "estimator": {"welch": {"segment_length": 4800}}})


def test_docs_stream_tables_and_schemas_are_the_codes():
    assert topics_doc.main(["--check", str(DOC)]) == 0, "run: python -m bench.nodes.topics_doc docs/topics.md"


def test_splice_refuses_a_file_without_the_markers():
    with pytest.raises(ValueError, match="no generated section"):
        topics_doc.render("# no markers here\n")


def test_every_consumer_is_started_before_its_producer():
    for s in g.GRAPH.streams:
        for c in s.forward_consumers():
            assert START_ORDER.index(c) < START_ORDER.index(s.node), (s.path, START_ORDER)
    assert set(START_ORDER) == set(g.GRAPH.node_names)


def test_the_controller_closes_the_loop_and_starts_the_run():
    """platform -> controller is the loop's feedback edge: the controller is armed last (the source)."""
    acc, drive = g.GRAPH.stream("platform/accelerometers"), g.GRAPH.stream("controller/drive")
    assert "controller" in acc.consumers and acc.feedback == ("controller",)
    assert drive.consumers == ("platform",) and drive.channels == tuple(f"coil{k}" for k in range(1, 7))
    assert set(drive.units) == {"A"}
    assert START_ORDER[-1] == "controller" == g.GRAPH.source
    assert START_ORDER.index("platform") < START_ORDER.index("controller")
    # Without the mark the loop is a cycle, and a feedback mark must name a consumer.
    nodes = (g.NodeSpec("a", "first"), g.NodeSpec("b", "second"))
    ab = g.Stream("a", "x", ("v",), ("m",), g.Rate.FULL, "a to b", consumers=("b",))
    ba = g.Stream("b", "y", ("v",), ("m",), g.Rate.FULL, "b to a", consumers=("a",), feedback=("a",))
    assert g.Graph(nodes, (ab, ba)).start_order() == ("b", "a")
    with pytest.raises(ValueError, match="feedback edge to 'c', which is not a consumer"):
        g.Stream("b", "z", ("v",), ("m",), g.Rate.FULL, "b to a", consumers=("a",), feedback=("c",))


def test_a_cycle_or_an_unknown_node_is_refused():
    nodes = (g.NodeSpec("a", "first"), g.NodeSpec("b", "second"))
    ab = g.Stream("a", "x", ("v",), ("m",), g.Rate.FULL, "a to b", consumers=("b",))
    ba = g.Stream("b", "y", ("v",), ("m",), g.Rate.FULL, "b to a", consumers=("a",))
    with pytest.raises(ValueError, match="cycle"):
        g.Graph(nodes, (ab, ba)).start_order()
    with pytest.raises(ValueError, match="unknown node 'c'"):
        g.Graph(nodes, (g.Stream("a", "z", ("v",), ("m",), g.Rate.FULL, "to c", consumers=("c",)),))
    with pytest.raises(ValueError, match="declared twice"):
        g.Graph(nodes, (ab, ab))
    with pytest.raises(ValueError, match="2 channels but 1 units"):
        g.Stream("a", "w", ("u", "v"), ("m",), g.Rate.FULL, "bad")


def test_samples_of_a_complete_run_follow_the_rate():
    rates = g.StreamRates(24000.0, 7)
    phase = g.GRAPH.stream("meter/phase")
    assert rates.samples(phase, 100) == 15  # ceil(100 / 7): outputs at input samples 0, 7, ..., 98
    assert rates.samples(g.GRAPH.stream("meter/sensors"), 100) == 100
    assert rates.of(phase) == pytest.approx(24000.0 / 7, rel=1e-15)
    assert rates.of(g.GRAPH.stream("estimator/psd")) is None
    with pytest.raises(ValueError, match="output_decimation must be an integer >= 1"):
        g.StreamRates(24000.0, 0)


@pytest.mark.parametrize("drive_on", [False, True])
def test_the_nodes_publish_exactly_the_graphs_streams(drive_on):
    """Run one short run in process and compare what went over the bus with the graph."""
    cfg = merge(load_config(), SHORT)
    setup = lab_setup(cfg)
    spec = next(s for s in campaign_runs(setup) if s.drive_on is drive_on)
    with InProcessExecutor(cfg) as ex:
        seen: dict[str, int] = {}
        subs = [ex.subscriber(s.node, s.name, on_block=lambda b, p=s.path: seen.__setitem__(p, seen.get(p, 0) + 1))
                for s in g.GRAPH.streams]
        result = ex(setup, spec)
        for sub in subs:
            sub.close()
    want = {s.path for s in g.GRAPH.streams if s.when.applies(drive_on)}
    assert set(seen) == want
    n_blocks = -(-result.n_samples // setup.block_size)
    for path in want - {"estimator/psd"}:
        assert seen[path] == n_blocks, path
    assert seen["estimator/psd"] >= 1


def _complete_statuses(n_total: int, drive_on: bool, rates: g.StreamRates, block: int) -> dict:
    runs = {name: {"samples": n_total, "blocks": -(-n_total // block), "published": {}, "streams": {}}
            for name in g.GRAPH.node_names}
    for s in g.GRAPH.streams:
        if s.when.applies(drive_on):
            n = rates.samples(s, n_total)
            runs[s.node]["published"][s.name] = n
            for c in s.consumers:
                runs[c]["streams"][s.path] = {"samples": n, "last": True}
    return runs


def test_completeness_check_names_the_stream_and_node_that_fall_short():
    cfg = load_config()
    setup = lab_setup(merge(cfg, SHORT))
    rates = stream_rates(cfg)
    spec = next(s for s in campaign_runs(setup) if s.drive_on)
    n = 36000
    runs = _complete_statuses(n, True, rates, setup.block_size)
    check_complete(runs, spec, n, rates, setup.block_size)  # complete: no error
    runs["meter"]["published"]["casing_accelerometers"] = n - 10
    runs["estimator"]["streams"]["meter/phase"]["last"] = False
    with pytest.raises(RunIncomplete) as err:
        check_complete(runs, spec, n, rates, setup.block_size)
    msg = str(err.value)
    assert f"node meter published {n - 10} of {n} samples on meter/casing_accelerometers" in msg
    assert f"node estimator received {n} of {n} samples on meter/phase (no end-of-run block)" in msg
