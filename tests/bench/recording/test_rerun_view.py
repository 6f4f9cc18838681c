"""The Rerun layer: what lands in the .rrd file (read back with rerun.chunk.RrdReader), decimation,
pose and spectrum geometry, loopback-only serving, headless live viewing, and input validation."""

from __future__ import annotations

import dataclasses
import socket
from pathlib import Path

import numpy as np
import pytest
import rerun.chunk as rc
from scipy.spatial.transform import Rotation

from bench.recording import blueprint as bp
from bench.config import ConfigError, build, load_config
from bench.recording.view import (
    RerunParams,
    RerunRecorder,
    block_start_index,
    display_indices,
    rotation_matrix,
    rotation_vector_to_quaternion,
    sample_times_ns,
    spectrum_levels,
)

FS = 24_000.0  # the bench's sample rate (paper Section 4.1: NI4472 at 24 kHz) [Hz]


@pytest.fixture(autouse=True)
def _private_rerun_home(tmp_path, monkeypatch):
    """Keep Rerun's config/analytics files (if any part writes them) out of the user's home."""
    for var in ("HOME", "XDG_CONFIG_HOME", "XDG_DATA_HOME"):
        monkeypatch.setenv(var, str(tmp_path / "home" / var.lower()))
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)


@pytest.fixture
def params() -> RerunParams:
    return build(RerunParams, load_config()["rerun"], "rerun")  # the caller builds them: the recorder reads no config


def _chunks(path: Path, entity: str, static: bool = False) -> list:
    return [c for c in rc.RrdReader(path).stream().to_chunks()
            if c.entity_path == "/" + entity and c.is_static == static]


def _column(path: Path, entity: str, component: str) -> tuple[np.ndarray, list]:
    """Times [ns] and values (one Python list per row) of a temporal component, sorted by time."""
    times, values = [], []
    for c in _chunks(path, entity):
        batch = c.to_record_batch()
        if component not in batch.schema.names:
            continue
        times.append(batch.column(bp.TIMELINE).cast("int64").to_numpy())
        values.extend(batch.column(component).to_pylist())
    t = np.concatenate(times)
    order = np.argsort(t, kind="stable")
    return t[order], [values[i] for i in order]


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _listeners(port: int) -> set[str]:
    """Local addresses (hex, as in /proc/net/tcp*) listening on ``port``."""
    found = set()
    for table in ("/proc/net/tcp", "/proc/net/tcp6"):
        for line in Path(table).read_text().splitlines()[1:]:
            fields = line.split()
            addr, hexport = fields[1].rsplit(":", 1)
            if fields[3] == "0A" and int(hexport, 16) == port:
                found.add(addr)
    return found


# ------------------------------------------------------------------------------------------- config
def test_defaults_build_and_bad_values_are_named(params):
    assert params.bind_ip == "127.0.0.1" and params.display_decimation >= 1
    cfg = load_config()
    for key, bad in (("bind_ip", "0.0.0.0"), ("live_mode", "window"), ("display_decimation", 0),
                     ("spectrum_f_max_hz", 0.5), ("connect_url", "http://127.0.0.1:9876")):
        with pytest.raises(ConfigError, match=key):
            build(RerunParams, {**cfg["rerun"], key: bad}, "rerun")


# -------------------------------------------------------------------------------------- decimation
def test_display_decimation_is_block_size_independent():
    rng = np.random.default_rng(0)
    n_total, d = 10_000, 12
    cuts = np.sort(rng.choice(np.arange(1, n_total), size=37, replace=False))
    kept = [i0 + display_indices(i0, i1 - i0, d)
            for i0, i1 in zip(np.r_[0, cuts], np.r_[cuts, n_total], strict=True)]
    np.testing.assert_array_equal(np.concatenate(kept), np.arange(0, n_total, d))


def test_block_start_index_checks_the_sample_grid():
    assert block_start_index(123_457 / FS, FS) == 123_457
    with pytest.raises(ValueError, match="sample grid"):
        block_start_index(0.5 / FS, FS)
    with pytest.raises(ValueError, match="fs_hz"):
        block_start_index(0.0, 0.0)


def test_sample_times_are_rounded_nanoseconds():
    i = np.array([0, 1, 2, 23_999, 1_440_000])
    expected = np.rint(i * 1e9 / FS).astype(np.int64)  # 41 666.67 ns per sample, rounded
    np.testing.assert_array_equal(sample_times_ns(i, FS).astype(np.int64), expected)


# -------------------------------------------------------------------------------- file round trip
def test_time_blocks_in_the_file_match_the_decimated_stream(tmp_path, params):
    rng = np.random.default_rng(1)
    x = rng.standard_normal((6, 4800))
    names = [f"leg {i + 1}" for i in range(6)]
    paths = []
    for label, block in (("a", 240), ("b", 1000)):
        path = tmp_path / f"{label}.rrd"
        with RerunRecorder("test-bench", "run", path, False, None, params, quiet=True) as rec:
            for i0 in range(0, x.shape[1], block):
                rec.log_time_block(bp.LEG_ACCELEROMETERS, i0 / FS, FS, x[:, i0:i0 + block], names)
        paths.append(path)
    d = params.display_decimation
    for path in paths:
        t, v = _column(path, bp.LEG_ACCELEROMETERS, "Scalars:scalars")
        np.testing.assert_array_equal(t, np.rint(np.arange(0, 4800, d) * 1e9 / FS).astype(np.int64))
        np.testing.assert_array_equal(np.array(v), x[:, ::d].T)
        static = _chunks(path, bp.LEG_ACCELEROMETERS, static=True)[0].to_record_batch()
        assert static.column("SeriesLines:names").to_pylist() == [names]


def test_a_run_writes_every_entity_and_the_layout(tmp_path, params):
    path = tmp_path / "runs" / "run.rrd"
    p = dataclasses.replace(params, record_raw=True)
    f = np.arange(0.0, 2001.0)
    psd = np.vstack([1e-6 / (1 + (f / 50) ** 2), 2e-6 / (1 + (f / 80) ** 2)])
    h = 1.0 / (1 + 1j * f / 40.0)
    ang = np.arange(6) * np.pi / 3
    base = np.c_[0.35 * np.cos(ang), 0.35 * np.sin(ang), np.zeros(6)]
    top = np.c_[0.2 * np.cos(ang + 0.5), 0.2 * np.sin(ang + 0.5), np.zeros(6)]
    n = 24_000  # 1 s
    with RerunRecorder("test-bench", "run-7", path, False, None, p, quiet=True) as rec:
        sig = np.sin(2 * np.pi * 88.0 * np.arange(n) / FS)
        rec.log_time_block(bp.SENSORS, 0.0, FS, np.vstack([sig, 0.9 * sig]), ["s1", "s2"])
        rec.log_time_block(bp.FLOW, 0.0, FS, 0.1 + 0 * sig, ["flow"])
        rec.log_platform_geometry([0.25, 0.25, 0.02], [0, 0, 0.35], [0.1, 0.05, 0.08], [0, 0, 0.1], base, top)
        t = np.arange(n) / FS
        logged = rec.log_platform_pose(t, 1e-6 * np.c_[t, t, t], np.zeros((n, 3)))
        for k in range(3):
            rec.log_spectrum("psd/act_cor", f, psd * (1 + 0.1 * k), "psd", model=(f, psd),
                             channel_names=["y_act", "y_cor"], t_s=0.5 * (k + 1))
        rec.log_spectrum("tf/y_cor_a_y", f, h, "tf_mag", model=(f, h), t_s=1.0)
        rec.log_spectrum("coherence/dominant", f, np.full(f.size, 0.9), "coherence", t_s=1.0)
        rec.log_scalar(f"{bp.STATS}/averages", 1.0, 3)
        rec.log_text("node lost: meter", level="WARN", t_s=0.7)
    assert rec.message is not None and f"rerun {path}" in rec.message
    d = p.display_decimation
    assert len(_column(path, bp.SENSORS, "Scalars:scalars")[0]) == n // d
    assert len(_column(path, bp.FLOW, "Scalars:scalars")[0]) == n // d
    # Poses: the first of each 1/pose_rate interval (one per 10 ms), plus the rest pose at t = 0.
    assert logged == round(p.pose_rate_hz * n / FS)
    t_top, _ = _column(path, bp.PLATFORM_TOP, "Transform3D:translation")
    assert len(t_top) == logged + 1
    assert len(_column(path, bp.PLATFORM_LEGS, "LineStrips3D:strips")[0]) == logged + 1
    base_spec = bp.spectrum_view_origin("psd/act_cor")
    assert len(_column(path, f"{base_spec}/estimate", "LineStrips2D:strips")[0]) == 3
    assert len(_column(path, f"{base_spec}/model", "LineStrips2D:strips")[0]) == 1  # unchanged model
    assert _chunks(path, f"{base_spec}/grid", static=True)
    _, texts = _column(path, bp.EVENTS, "TextLog:text")
    assert [row[0] for row in texts] == ["run started: run-7", "node lost: meter"]
    # The full-rate file: same recording id, /raw/ paths, every sample.
    raw = path.with_suffix(".raw.rrd")
    t_raw, v_raw = _column(raw, f"{bp.RAW}/{bp.SENSORS}", "Scalars:scalars")
    assert len(t_raw) == n
    np.testing.assert_array_equal(np.array(v_raw)[:, 0], sig)
    reader = rc.RrdReader(path)
    assert [(s.application_id, s.recording_id) for s in reader.recordings()] == [("test-bench", "run-7")]
    assert [s.application_id for s in reader.blueprints()] == ["test-bench"]
    assert [s.recording_id for s in rc.RrdReader(raw).recordings()] == ["run-7"]


# ------------------------------------------------------------------------------------ geometry
def test_rotations_match_scipy():
    rv = np.array([[1e-3, -2e-3, 5e-4], [0.3, 0.2, -0.1], [0.0, 0.0, 0.0]])
    np.testing.assert_allclose(rotation_vector_to_quaternion(rv), Rotation.from_rotvec(rv).as_quat(),
                               atol=1e-15)
    np.testing.assert_allclose(rotation_matrix(rv), Rotation.from_rotvec(rv).as_matrix(), atol=1e-15)


def test_given_leg_endpoints_are_exaggerated_about_the_rest_pose(tmp_path, params):
    """Legs passed by the caller and legs drawn from the joints agree (to first order in k * angle)."""
    ang = np.arange(6) * np.pi / 3
    base = np.c_[0.35 * np.cos(ang), 0.35 * np.sin(ang), np.zeros(6)]
    top = np.c_[0.2 * np.cos(ang + 0.5), 0.2 * np.sin(ang + 0.5), np.zeros(6)]
    home = np.array([0.0, 0.0, 0.35])
    pos, rot = np.array([2e-6, -1e-6, 3e-6]), np.array([1e-6, 2e-6, -1e-6])
    true_top = home + pos + Rotation.from_rotvec(rot).apply(top)
    legs = np.stack([base, true_top], axis=1)
    strips = {}
    for given in (None, legs):
        path = tmp_path / f"legs_{given is None}.rrd"
        with RerunRecorder("test-bench", "run", path, False, None, params, quiet=True) as rec:
            rec.log_platform_geometry([0.25, 0.25, 0.02], home, [0.1, 0.05, 0.08], [0, 0, 0.1], base, top)
            rec.log_platform_pose(0.5, pos, rot, given)
        _, s = _column(path, bp.PLATFORM_LEGS, "LineStrips3D:strips")
        strips[given is None] = np.array(s[-1], dtype=float)
    k = params.pose_exaggeration
    # Second-order difference ~ (k |rot|)^2 * r = (2.4e-3)^2 * 0.2 m ~ 1e-6 m.
    np.testing.assert_allclose(strips[True], strips[False], atol=2e-6)
    np.testing.assert_allclose(strips[False][:, 1], home + top + k * (true_top - home - top), atol=1e-12)


# ------------------------------------------------------------------------------------ spectra
def test_spectrum_levels():
    np.testing.assert_allclose(spectrum_levels(np.array([1e-6, 1e-3]), "psd", 160.0, 100.0), [-60.0, -30.0])
    h = np.array([0.1 + 0.0j, 0.0 + 10.0j])
    np.testing.assert_allclose(spectrum_levels(h, "tf_mag", 160.0, 100.0), [-20.0, 20.0])
    np.testing.assert_allclose(spectrum_levels(np.array([0.0, 1.0]), "psd", 50.0, 100.0), [-50.0, 0.0])
    np.testing.assert_allclose(spectrum_levels(np.array([0.25, 1.0]), "coherence", 160.0, 100.0), [25, 100])


# ------------------------------------------------------------------------------------ live
def test_headless_live_records_to_file_and_says_how_to_open_it(tmp_path, params, capsys):
    path = tmp_path / "live.rrd"
    with RerunRecorder("test-bench", "run", path, True, None, params) as rec:
        rec.log_time_block(bp.PHASE, 0.0, FS, np.zeros(240), ["dphi"])
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and "no display" in err and f"`rerun {path}`" in err
    assert rec.viewer_process is None
    assert len(_column(path, bp.PHASE, "Scalars:scalars")[0]) == 240 // params.display_decimation


def test_a_viewer_that_cannot_open_a_window_is_reported_and_gone(tmp_path, params, monkeypatch):
    """With a $DISPLAY that leads nowhere the spawned viewer dies: file only, no process left."""
    monkeypatch.setenv("DISPLAY", ":99")
    p = dataclasses.replace(params, port=_free_port(), spawn_timeout_s=3.0)
    with RerunRecorder("test-bench", "run", tmp_path / "v.rrd", True, None, p, quiet=True) as rec:
        rec.log_time_block(bp.FLOW, 0.0, FS, np.ones(240), ["flow"])
    assert "did not come up" in rec.message and rec.live_url is None
    assert rec.viewer_process is not None and rec.viewer_process.poll() is not None
    assert len(_column(tmp_path / "v.rrd", bp.FLOW, "Scalars:scalars")[0]) == 240 // params.display_decimation


def test_served_grpc_binds_loopback_only(tmp_path, params):
    port = _free_port()
    p = dataclasses.replace(params, live_mode="serve", port=port)
    with RerunRecorder("test-bench", "run", tmp_path / "s.rrd", True, None, p, quiet=True) as rec:
        assert rec.live_url == f"rerun+http://127.0.0.1:{port}/proxy"
        assert _listeners(port) == {"0100007F"}  # 127.0.0.1, and nothing on 0.0.0.0 or ::
        socket.create_connection(("127.0.0.1", port), timeout=60).close()  # hang guard


def test_connect_streams_to_a_server_and_skips_an_absent_one(tmp_path, params, capsys):
    port = _free_port()
    serve = dataclasses.replace(params, live_mode="serve", port=port)
    url = f"rerun+http://127.0.0.1:{port}/proxy"
    with RerunRecorder("test-bench", "srv", None, True, None, serve, quiet=True):
        with RerunRecorder("test-bench", "run", tmp_path / "c.rrd", True, url, params, quiet=True) as rec:
            assert rec.live_url == url
            rec.log_time_block(bp.FLOW, 0.0, FS, np.ones(240), ["flow"])
        assert rec.close_error is None
    dead = f"rerun+http://127.0.0.1:{_free_port()}/proxy"
    with RerunRecorder("test-bench", "run", tmp_path / "d.rrd", True, dead, params) as rec:
        rec.log_time_block(bp.FLOW, 0.0, FS, np.ones(240), ["flow"])
    assert rec.live_url is None and f"no viewer or server at {dead}" in capsys.readouterr().err
    assert len(_column(tmp_path / "d.rrd", bp.FLOW, "Scalars:scalars")[0]) == 240 // params.display_decimation


def test_nothing_to_record_to_is_rejected(params, tmp_path):
    with pytest.raises(ValueError, match="nothing to record"):
        RerunRecorder("test-bench", "run", None, False, None, params)
    with pytest.raises(RuntimeError, match="no display"), RerunRecorder(
            "test-bench", "run", None, True, None, params, quiet=True):
        pass
    with pytest.raises(ValueError, match="record_raw"):
        RerunRecorder("test-bench", "run", None, True, None, dataclasses.replace(params, record_raw=True))


# ------------------------------------------------------------------------------------ bad input
def test_bad_input_is_named(tmp_path, params):
    f = np.arange(0.0, 100.0)
    with RerunRecorder("test-bench", "run", tmp_path / "bad.rrd", False, None, params, quiet=True) as rec:
        with pytest.raises(ValueError, match="NaN"):
            rec.log_time_block(bp.FLOW, 0.0, FS, np.array([0.0, np.nan]), ["flow"])
        with pytest.raises(ValueError, match="channel names"):
            rec.log_time_block(bp.SENSORS, 0.0, FS, np.zeros((2, 10)), ["s1"])
        rec.log_time_block(bp.SENSORS, 0.0, FS, np.zeros((2, 10)), ["s1", "s2"])
        with pytest.raises(ValueError, match="differ"):
            rec.log_time_block(bp.SENSORS, 10 / FS, FS, np.zeros((2, 10)), ["a", "b"])
        with pytest.raises(ValueError, match="sample grid"):
            rec.log_time_block(bp.FLOW, 0.3 / FS, FS, np.zeros(10), ["flow"])
        with pytest.raises(ValueError, match="negative"):
            rec.log_spectrum("psd/x", f, -np.ones(f.size), "psd")
        with pytest.raises(ValueError, match="complex"):
            rec.log_spectrum("coherence/x", f, np.ones(f.size) + 0j, "coherence")
        with pytest.raises(ValueError, match="kind"):
            rec.log_spectrum("psd/x", f, np.ones(f.size), "phase")
        with pytest.raises(ValueError, match="do not match"):
            rec.log_spectrum("psd/x", f, np.ones(f.size - 1), "psd")
        with pytest.raises(ValueError, match="position_m"):
            rec.log_platform_pose(0.0, np.zeros(2), np.zeros(3), np.zeros((6, 2, 3)))
        with pytest.raises(ValueError, match="non-decreasing"):
            rec.log_platform_pose(np.array([1.0, 0.5]), np.zeros((2, 3)), np.zeros((2, 3)),
                                  np.zeros((2, 6, 2, 3)))
        with pytest.raises(ValueError, match="level"):
            rec.log_text("x", level="LOUD")
