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
N_BLOCKS = 100  # 2000 samples: 20 periods
INTERVAL_S = 0.25  # tap report interval [s]
HANG_S = 120.0  # hang guard only: no test here asserts a duration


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
            proc.wait(HANG_S)


def test_tap_reports_rates_and_channel_statistics(stream):
    params, bench = stream
    # A demo of its own: it waits for the tap's subscription, then sends blocks 0..N_BLOCKS-1, paced.
    key = keys.stream(bench, "paced", "signal")
    proc = subprocess.Popen(demo_argv(bench, params.rendezvous, "--node", "paced", "--rate", str(RATE), "--block",
                                      str(BLOCK), "--fs", str(FS), "--blocks", str(N_BLOCKS), "--wait-matching",
                                      str(HANG_S)))
    try:
        lines = []
        stats = tap(key, max_blocks=N_BLOCKS, duration_s=HANG_S, out=lines.append, params=params,
                    interval_s=INTERVAL_S)
        assert proc.wait(HANG_S) == 0
    finally:
        proc.kill()
        proc.wait()
    assert stats.gaps == 0 and stats.rejected == {}
    assert stats.blocks == N_BLOCKS and stats.samples == N_BLOCKS * BLOCK
    a, b = stats.per_key[key].channels["a"], stats.per_key[key].channels["b"]
    # Channel k carries (k + 1) sin(2 pi 10 Hz t) from sample 0: N_BLOCKS x BLOCK samples are 20 whole
    # periods, so RMS (k + 1)/sqrt(2), mean 0 and peaks +-(k + 1) (sampled at 1 kHz: sin = 1 at 25 ms).
    assert a.rms == pytest.approx(1 / np.sqrt(2), rel=1e-9) and b.rms == pytest.approx(np.sqrt(2), rel=1e-9)
    assert abs(a.mean) < 1e-12 and abs(b.mean) < 1e-12
    assert a.lo == pytest.approx(-1, abs=1e-12) and b.hi == pytest.approx(2, abs=1e-12)
    report = "\n".join(lines)
    total = report[report.index(f"total {key}"):]
    assert "gaps 0" in total and "a [1]: mean" in total and f"({N_BLOCKS} blocks, fs {FS:g} Hz)" in total
    blocks_s, samples_s = (float(total.split(unit)[0].rsplit(" ", 1)[1]) for unit in (" blocks/s", " samples/s"))
    assert blocks_s == pytest.approx(N_BLOCKS / stats.duration_s, abs=0.05)  # the printed rate is count / time
    assert samples_s == pytest.approx(blocks_s * BLOCK, abs=0.05 * BLOCK + 0.05)
    # Interval reports: the demo cannot send its blocks in less than (N_BLOCKS - 1) / RATE = 1.98 s, so
    # the tap, reporting every INTERVAL_S, has reported before its total.
    assert report.index(f"] {key}: gaps") < report.index(f"total {key}")


def test_tap_stops_after_max_blocks_on_a_wildcard(stream):
    params, bench = stream
    stats = tap(keys.everything(bench), max_blocks=10, duration_s=HANG_S, out=lambda line: None, params=params)
    full = keys.stream(bench, "demo", "signal")
    assert stats.blocks == 10 and full in stats.per_key and set(stats.per_key) <= {full, keys.monitor_of(full)}
    assert stats.duration_s < HANG_S  # stopped by the block count, not by the duration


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
