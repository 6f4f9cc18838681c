"""``bench tap``: rates and channel statistics of a live stream; the zenoh-cli decoder."""

import json
import subprocess
import uuid

import numpy as np
import pytest

from bench.cli.tap import cli_decoder, tap
from bench.transport import keys
from bench.transport.codec import encode_block
from bench.transport.testing import demo_argv, loopback_params, router

RATE = 50.0  # blocks/s of the demo stream
BLOCK = 20  # samples per block
FS = 1000.0  # [Hz]; the demo's 10 Hz sine has whole periods in every 100 blocks


@pytest.fixture(scope="module")
def stream():
    params = loopback_params()
    bench = f"tap{uuid.uuid4().hex[:6]}"
    with router(params):
        proc = subprocess.Popen(demo_argv(bench, params.rendezvous, "--rate", str(RATE), "--block", str(BLOCK),
                                          "--fs", str(FS), "--linger"))
        try:
            yield params, bench
        finally:
            proc.terminate()
            proc.wait(10)


def test_tap_reports_rates_and_channel_statistics(stream):
    params, bench = stream
    key = keys.stream(bench, "demo", "signal")
    lines = []
    stats = tap(key, duration_s=2.5, out=lines.append, params=params)
    assert stats.gaps == 0 and stats.rejected == {}
    # Paced at RATE blocks/s; allow for start-up (the first interval) and a loaded machine.
    assert 0.6 * RATE * 2.5 <= stats.blocks <= 1.1 * RATE * 2.5
    assert stats.samples == stats.blocks * BLOCK
    a, b = stats.per_key[key].channels["a"], stats.per_key[key].channels["b"]
    # Channel k carries (k + 1) sin(2 pi 10 Hz t): RMS (k + 1)/sqrt(2) over whole periods, +-(k + 1) peaks.
    # The run need not cover whole periods: the tolerances allow for a partial one in ~2 s of data.
    assert a.rms == pytest.approx(1 / np.sqrt(2), rel=0.03) and b.rms == pytest.approx(np.sqrt(2), rel=0.03)
    assert abs(a.mean) < 0.05 and abs(b.mean) < 0.1
    assert a.lo == pytest.approx(-1, abs=1e-3) and b.hi == pytest.approx(2, abs=1e-3)
    report = "\n".join(lines)
    assert report.count("blocks/s") >= 3  # at least two 1 s reports and the final one
    assert f"total {key}" in report and "a [1]: mean" in report and "gaps 0" in report


def test_tap_stops_after_max_blocks_on_a_wildcard(stream):
    params, bench = stream
    stats = tap(keys.everything(bench), max_blocks=10, duration_s=10, out=lambda line: None, params=params)
    assert stats.blocks == 10 and set(stats.per_key) == {keys.stream(bench, "demo", "signal")}
    assert stats.duration_s < 5


def test_tap_needs_an_endpoint_for_a_wildcard_bench():
    with pytest.raises(ValueError, match="names no bench"):
        tap("cmfm/*/meter/sensors", duration_s=0.1, params=loopback_params())


def test_cli_decoder_line():
    data = np.array([[1.0, 3.0], [-2.0, 2.0]])
    buf = encode_block(data, seq=4, first_sample=8, fs_hz=FS, channels=["a", "b"], units=["V", "A"],
                       meta={"run_id": "r7"})
    line = json.loads(cli_decoder("cmfm/x/n/s", buf))
    assert (line["seq"], line["first_sample"], line["n_samples"], line["run_id"]) == (4, 8, 2, "r7")
    assert line["channels"]["a"] == {"unit": "V", "mean": 2.0, "min": 1.0, "max": 3.0}
    assert json.loads(cli_decoder("k", b"junk"))["fault"] == "truncated"


def test_the_zenoh_cli_decoder_is_registered_as_an_entry_point():
    """zenoh-cli 0.7 loads ``--decoder NAME`` from the entry-point group ``zenoh_cli.codecs.decoders``."""
    from importlib.metadata import entry_points

    (ep,) = [e for e in entry_points(group="zenoh_cli.codecs.decoders") if e.name == "cmfm"]
    assert ep.load() is cli_decoder
