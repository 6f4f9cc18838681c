"""Checked casing-acceleration blocks from recordings: clipping, NaN/Inf, rates, missing channels, length."""

import numpy as np
import pytest
from scipy import signal

import bench.readers.casing_stream as cs
from bench.readers.casing_stream import CasingStream, ClipDetector
from bench.readers.channel_map import read_channel_map
from bench.readers.params import ClipParams
from bench.readers.records import RecordError
from tests.bench.site.synthetic import casing_motion, volts, write_map, write_npz

FS = 2400.0


def _stream(paths, cmap, min_s=1.0, f_max=1000.0):
    return CasingStream(paths, cmap, ClipParams(), lambda fs: min_s, f_max)


def _blocks(stream):
    return np.concatenate([b for blocks in stream.records() for b in blocks], axis=1)


@pytest.fixture
def site(tmp_path):
    a0 = casing_motion(int(20 * FS), FS)
    return tmp_path, a0, write_npz(tmp_path / "rec.npz", volts(a0), FS), read_channel_map(write_map(tmp_path / "m.toml"))


def test_stream_recovers_the_casing_motion_whatever_the_chunk_size(site, monkeypatch):
    _, a0, rec, cmap = site
    outs = []
    for chunk in (240, 1000, 24000):
        monkeypatch.setattr(cs, "CHUNK_SAMPLES", chunk)
        outs.append(_blocks(_stream([rec], cmap)))
    np.testing.assert_allclose(outs[0], a0, atol=1e-12)
    for o in outs[1:]:
        np.testing.assert_array_equal(o, outs[0])


def test_nan_names_file_channel_and_sample(site):
    tmp, a0, _, cmap = site
    v = volts(a0)
    v[3, 1234] = np.nan
    rec = write_npz(tmp / "nan.npz", v, FS)
    with pytest.raises(RecordError, match=r"nan.npz: channel 'ai3': sample 1234 is nan"):
        _blocks(_stream([rec], cmap))


def test_clipped_channel_is_refused(site):
    tmp, a0, _, cmap = site
    v = volts(a0)
    rail = np.percentile(v[5], 99)
    v[5] = np.minimum(v[5], rail)  # a DAQ at its positive full scale
    rec = write_npz(tmp / "clip.npz", v, FS)
    with pytest.raises(RecordError, match=r"clip.npz: channel 'ai5': clipped"):
        _blocks(_stream([rec], cmap))


def test_missing_channel_rate_and_short_record(site):
    tmp, a0, rec, cmap = site
    v = volts(a0)
    np.savez(tmp / "few.npz", data=np.ascontiguousarray(v[:7].T), fs_hz=FS,
             channels=np.array([f"ai{i}" for i in range(7)]))
    with pytest.raises(RecordError, match=r"channel\(s\) \['ai7'\] of the map m.toml are missing"):
        _stream([tmp / "few.npz"], cmap)
    np.savez(tmp / "norate.npz", data=np.ascontiguousarray(v.T), channels=np.array([f"ai{i}" for i in range(8)]))
    with pytest.raises(RecordError, match="missing sample rate"):
        _stream([tmp / "norate.npz"], cmap)
    cmap_48k = read_channel_map(write_map(tmp / "m48.toml", sample_rate_hz=4800.0))
    with pytest.raises(RecordError, match="wrong sample rate: the file states 2400 Hz, the map m48.toml says 4800 Hz"):
        _stream([rec], cmap_48k)
    with pytest.raises(RecordError, match="wrong sample rate: 2400 Hz puts Nyquist"):
        _stream([rec], cmap, f_max=1500.0)
    with pytest.raises(RecordError, match="record too short: 20 s"):
        _stream([rec], cmap, min_s=30.0)


@pytest.mark.parametrize("block", [1, 240, 1000, 24000])
def test_clip_detector_is_block_size_invariant(block):
    rng = np.random.default_rng(0)
    # an oversampled (band-limited) signal, as a DAQ records it: clipping makes flat tops
    x = signal.sosfilt(signal.butter(4, 0.05, output="sos"), rng.standard_normal(20000))
    x /= x.std()
    clipped = np.clip(x, -2.5, 2.5)
    for data, expect in ((x, False), (clipped, True)):
        d = ClipDetector(ClipParams(), None)
        for k in range(0, data.size, block):
            d.process(data[k:k + block])
        assert d.clipped is expect
    d = ClipDetector(ClipParams(), full_scale=2.5)
    for k in range(0, clipped.size, block):
        d.process(clipped[k:k + block])
    assert d.clipped
    ref = ClipDetector(ClipParams(), full_scale=2.5)
    ref.process(clipped)
    assert d.first_clip == ref.first_clip
    ok = ClipDetector(ClipParams(), full_scale=2.5)
    ok.process(x * 2.4 / np.abs(x).max())
    assert not ok.clipped


def test_with_a_known_full_scale_a_quantised_tone_below_it_is_not_clipping():
    # 16-bit quantised 1 Hz tone at 0.9 of full scale: its crests repeat one code for ~20 samples each
    # period. Without the full scale that looks like flat tops at the extreme (the documented limit of the
    # heuristic); with it, the level check is exact.
    t = np.arange(int(24000 * 10.3)) / 24000
    x = np.round(0.9 * np.sin(2 * np.pi * 1.0 * t + 0.3) * 32767) / 32768
    d = ClipDetector(ClipParams(), full_scale=1.0)
    d.process(x)
    assert not d.clipped
    heuristic = ClipDetector(ClipParams(), None)
    heuristic.process(x)
    assert heuristic.clipped
