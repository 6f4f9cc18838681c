"""The bench's Rerun layer: record a run to an ``.rrd`` file and, optionally, show it live.

Independent of the physics: every function takes plain arrays. Streams (24 kHz blocks) go out with
``send_columns``, never one ``log`` per sample; they are decimated for display
(:func:`display_indices`) and sent in batches of ``display_batch_s`` (one Rerun chunk each), and may be
recorded at full rate into a second file. Spectra are
drawn as 2-D line strips over log frequency (:func:`spectrum_strips`; why, see
:mod:`bench.recording.blueprint`). Entity paths and the layout are in :mod:`bench.recording.blueprint`.

Live viewing (``[rerun] live_mode``): "spawn" starts the native viewer bound to ``bind_ip`` (loopback)
and streams to it; "connect" streams to a running viewer or server; "serve" hosts a gRPC server in this
process on ``bind_ip:port`` for a viewer started later (``rerun --connect URL``). Without a display,
"spawn" records to the file only and says how to open it. Every server the bench starts binds loopback:
``rr.serve_grpc()`` and ``rr.spawn()`` bind 0.0.0.0 with no option, so the bench uses
``rr.GrpcServerSink(bind_ip=...)`` and the viewer's ``--bind`` flag instead.
"""

from __future__ import annotations

import os
import socket
import subprocess
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from types import TracebackType
from typing import Any
from urllib.parse import urlsplit

import numpy as np
import rerun as rr

from bench.recording import blueprint as bp
from bench.recording.params import LIVE_MODES, URL_SCHEMES, RerunParams, _check_url  # noqa: F401 (re-exported)

#: A block's start time may be off the sample grid by this many samples (float rounding) [-].
TIME_GRID_TOL_SAMPLES = 1e-6
#: Pose times within this fraction of a pose interval of a bin edge count as on the edge [-].
POSE_BIN_TOL = 1e-9
#: Rerun's gRPC port when a URL names none.
DEFAULT_GRPC_PORT = 9876
SPECTRUM_KINDS = ("psd", "tf_mag", "coherence")
# Colours of the curves of one spectrum entity (tab10); a model curve is its estimate's colour
# lightened by MODEL_LIGHTEN towards white, drawn thin on top of the (noisy) estimate.
PALETTE = np.array(
    [[31, 119, 180], [255, 127, 14], [44, 160, 44], [214, 39, 40], [148, 103, 189],
     [140, 86, 75], [227, 119, 194], [127, 127, 127], [188, 189, 34], [23, 190, 207]],
    dtype=np.uint8,
)
MODEL_LIGHTEN = 0.65
GRID_COLOR = (90, 90, 90, 255)
DECADE_COLOR = (140, 140, 140, 255)


def has_display(env: dict[str, str] | None = None) -> bool:
    """Whether a native viewer window can open: ``$DISPLAY`` or ``$WAYLAND_DISPLAY`` is set."""
    env = os.environ if env is None else env
    return bool(env.get("DISPLAY") or env.get("WAYLAND_DISPLAY"))


def rerun_executable() -> Path:
    """The real ``rerun`` binary of the installed SDK.

    ``venv/bin/rerun`` is a Python wrapper that runs this binary as a child: stopping the wrapper would
    leave the viewer running, so the bench starts the binary itself.
    """
    import rerun_cli

    exe = Path(rerun_cli.__file__).parent / ("rerun.exe" if sys.platform.startswith("win") else "rerun")
    if not exe.is_file():
        raise FileNotFoundError(f"rerun binary not found at {exe}")
    return exe


# ------------------------------------------------------------------------------------- pure helpers
def display_indices(i0: int, n: int, decimation: int) -> np.ndarray:
    """Indices into a block of ``n`` samples starting at absolute sample ``i0`` that are kept for display.

    A sample is kept when its absolute index is a multiple of ``decimation``, so the kept set does not
    depend on how the stream is cut into blocks.
    """
    first = (-int(i0)) % decimation
    return np.arange(first, n, decimation)


def block_start_index(t0_s: float, fs_hz: float) -> int:
    """The absolute sample index of a block starting at ``t0_s`` [s] sampled at ``fs_hz`` [Hz].

    Raises ValueError if ``t0_s`` is not on the sample grid.
    """
    if not (np.isfinite(fs_hz) and fs_hz > 0):
        raise ValueError(f"fs_hz must be a finite number > 0, got {fs_hz!r}")
    if not np.isfinite(t0_s) or t0_s < 0:
        raise ValueError(f"t0_s must be a finite time >= 0 [s], got {t0_s!r}")
    x = float(t0_s) * float(fs_hz)
    i0 = round(x)
    if abs(x - i0) > TIME_GRID_TOL_SAMPLES * max(1.0, abs(x)):
        raise ValueError(f"t0_s = {t0_s!r} s is not on the sample grid of fs_hz = {fs_hz!r} Hz "
                         f"(t0_s * fs_hz = {x!r})")
    return i0


def sample_times_ns(indices: np.ndarray, fs_hz: float) -> np.ndarray:
    """Times of absolute sample ``indices`` as ``timedelta64[ns]``, rounded to the nearest ns.

    Rerun's ``TimeColumn(duration=float array)`` truncates ``t * 1e9`` towards zero, ``set_time`` rounds:
    giving it exact nanoseconds keeps both paths on one grid.
    """
    ns = np.rint(np.asarray(indices, dtype=np.float64) * (1e9 / float(fs_hz))).astype(np.int64)
    return ns.astype("timedelta64[ns]")


def _seconds_to_ns(t_s: np.ndarray) -> np.ndarray:
    return np.rint(np.asarray(t_s, dtype=np.float64) * 1e9).astype(np.int64).astype("timedelta64[ns]")


def rotation_vector_to_quaternion(rotvec: np.ndarray) -> np.ndarray:
    """Unit quaternions (x, y, z, w) of rotation vectors ``rotvec`` (..., 3) [rad] (axis * angle)."""
    rv = np.asarray(rotvec, dtype=float)
    angle = np.linalg.norm(rv, axis=-1, keepdims=True)
    half = 0.5 * angle
    # sin(a/2)/a -> 1/2 as a -> 0; np.sinc(x) = sin(pi x)/(pi x).
    scale = 0.5 * np.sinc(half / np.pi)
    return np.concatenate([rv * scale, np.cos(half)], axis=-1)


def rotation_matrix(rotvec: np.ndarray) -> np.ndarray:
    """Rotation matrices (..., 3, 3) of rotation vectors (..., 3) [rad] (Rodrigues' formula)."""
    q = rotation_vector_to_quaternion(rotvec)
    x, y, z, w = (q[..., i] for i in range(4))
    return np.stack([
        np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)], axis=-1),
        np.stack([2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)], axis=-1),
        np.stack([2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)], axis=-1),
    ], axis=-2)


def spectrum_levels(values: np.ndarray, kind: str, dynamic_range_db: float, coherence_height: float) -> np.ndarray:
    """Display levels of spectrum ``values``: 10 log10 PSD, 20 log10 |H| [dB], or coherence * height.

    dB levels more than ``dynamic_range_db`` below the maximum (zeros included) are set to that floor.
    """
    if kind == "coherence":
        return coherence_height * np.asarray(values, dtype=float)
    mag = np.abs(values) if kind == "tf_mag" else np.asarray(values, dtype=float)
    with np.errstate(divide="ignore"):
        level = (20.0 if kind == "tf_mag" else 10.0) * np.log10(mag)
    finite = level[np.isfinite(level)]
    if finite.size == 0:
        return np.zeros_like(level)
    return np.maximum(level, finite.max() - dynamic_range_db)


def spectrum_strips(f_hz: np.ndarray, levels: np.ndarray, decade_width: float) -> np.ndarray:
    """Points (n_curves, n_f, 2) of curves ``levels`` (n_curves, n_f) in a 2-D view.

    x = decade_width * log10(f); y = -level, because 2-D views point y down.
    """
    x = decade_width * np.log10(f_hz)
    return np.stack([np.broadcast_to(x, levels.shape), -levels], axis=-1)


def _grid_steps(span: float) -> float:
    for step in (10.0, 20.0, 40.0):
        if span <= 8 * step:
            return step
    return 10.0 ** np.ceil(np.log10(span / 8))


def _hz_label(f: float) -> str:
    return f"{f / 1000:g} kHz" if f >= 1000 else f"{f:g} Hz"


# ------------------------------------------------------------------------------------- recorder
class RerunRecorder:
    """A Rerun recording of one bench run: an ``.rrd`` file and/or a live viewer.

    Use as a context manager; the file holds the default layout (:func:`bench.recording.blueprint.build_blueprint`).

    Parameters
    ----------
    app_id
        Rerun application id (one layout per application).
    recording_id
        Rerun recording id; processes logging with the same id into one viewer merge into one recording.
    rrd_path
        File to record to, or None (then ``live`` must be true).
    live
        Also stream to a viewer (``params.live_mode``; ``connect_url`` overrides it).
    connect_url
        Stream live to this gRPC URL (``rerun+http://HOST:PORT/proxy``) regardless of ``live_mode``.
    params
        :class:`RerunParams`.
    spectrum_views
        Spectrum entities with a view in the layout.
    quiet
        Do not print :attr:`message` to stderr.

    Attributes
    ----------
    message
        One line on where the recording goes and how to open it (also printed unless ``quiet``).
    viewer_process
        The spawned viewer, if any (left running at close: it is the user's window).
    close_error
        Why flushing a live sink failed at close (the viewer went away), or None.
    """

    def __init__(
        self,
        app_id: str,
        recording_id: str,
        rrd_path: Path | None,
        live: bool,
        connect_url: str | None,
        params: RerunParams,
        *,
        spectrum_views: Sequence[str] = bp.DEFAULT_SPECTRUM_VIEWS,
        quiet: bool = False,
    ) -> None:
        if not isinstance(params, RerunParams):
            raise ValueError(f"params must be a RerunParams, got {type(params).__name__}")
        if not app_id or not recording_id:
            raise ValueError(f"app_id and recording_id must be non-empty, got {app_id!r}, {recording_id!r}")
        if rrd_path is None and not live:
            raise ValueError("rrd_path is None and live is False: nothing to record to")
        if rrd_path is not None and Path(rrd_path).suffix != ".rrd":
            raise ValueError(f"rrd_path must end in .rrd, got {str(rrd_path)!r}")
        if params.record_raw and rrd_path is None:
            raise ValueError("record_raw needs an rrd_path (the raw file is written beside it)")
        if connect_url is not None:
            _check_url("connect_url", connect_url)
        self.app_id = app_id
        self.recording_id = recording_id
        self.rrd_path = None if rrd_path is None else Path(rrd_path)
        self.raw_path = None if self.rrd_path is None or not params.record_raw else \
            self.rrd_path.with_suffix(".raw.rrd")
        self.live = live
        self.connect_url = connect_url
        self.params = params
        self.spectrum_views = tuple(spectrum_views)
        self.quiet = quiet
        self.message: str | None = None
        self.close_error: str | None = None
        self.live_url: str | None = None
        self.viewer_process: subprocess.Popen[bytes] | None = None
        self._rec: rr.RecordingStream | None = None
        self._raw: rr.RecordingStream | None = None
        self._channels: dict[str, tuple[str, ...]] = {}
        self._raw_channels: set[str] = set()
        self._pending: dict[str, tuple[list[np.ndarray], list[np.ndarray]]] = {}
        self._pending_poses: list[tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray | None]] = []
        self._t_last_s = 0.0
        self._last_pose_bin = -1
        self._geometry: dict[str, np.ndarray] | None = None
        self._models: dict[str, tuple[np.ndarray, np.ndarray]] = {}
        self._grids: dict[str, tuple[float, float, float, float]] = {}

    # --------------------------------------------------------------------------------- lifecycle
    def __enter__(self) -> RerunRecorder:
        self.open()
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        if exc is not None and self._rec is not None:
            self.log_text(f"run aborted: {exc_type.__name__ if exc_type else ''}: {exc}", level="ERROR")
        self.close()

    def open(self) -> None:
        """Create the recording and attach its sinks (file, live), with the layout."""
        if self._rec is not None:
            raise RuntimeError("recorder is already open")
        sinks: list[Any] = []
        notes: list[str] = []
        if self.rrd_path is not None:
            self.rrd_path.parent.mkdir(parents=True, exist_ok=True)
            sinks.append(rr.FileSink(str(self.rrd_path)))
        if self.live:
            sink, note = self._live_sink()
            notes.append(note)
            if sink is not None:
                sinks.append(sink)
        if not sinks:
            raise RuntimeError(f"no sink to record to: {notes[-1] if notes else 'no file, not live'}")
        if self.rrd_path is not None:
            raw = f" (+ full rate: {self.raw_path})" if self.raw_path is not None else ""
            notes.append(f"recording to {self.rrd_path}{raw}; open with `rerun {self.rrd_path}"
                         f"{' ' + str(self.raw_path) if self.raw_path is not None else ''}`")
        self._rec = rr.RecordingStream(self.app_id, recording_id=self.recording_id)
        self._rec.set_sinks(*sinks, default_blueprint=bp.build_blueprint(
            self.spectrum_views, self.params.time_window_s))
        if self.raw_path is not None:
            self._raw = rr.RecordingStream(self.app_id, recording_id=self.recording_id)
            self._raw.save(str(self.raw_path))
        self.message = "rerun: " + "; ".join(notes)
        if not self.quiet:
            print(self.message, file=sys.stderr)
        self._rec.log(bp.PLATFORM, rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
        self.log_text(f"run started: {self.recording_id}", t_s=0.0)

    def close(self) -> None:
        """Flush all sinks (at most ``flush_timeout_s``) and detach them. The spawned viewer stays open."""
        if self._rec is not None:
            self.flush_display()
        for rec in (self._rec, self._raw):
            if rec is None:
                continue
            try:
                rec.flush(timeout_sec=self.params.flush_timeout_s)
            except RuntimeError as exc:  # a live sink that went away; the file sink is still written
                self.close_error = f"rerun: flushing the live sink failed: {exc}"
                if not self.quiet:
                    print(self.close_error, file=sys.stderr)
            rec.disconnect()
        self._rec = None
        self._raw = None

    @property
    def recording(self) -> rr.RecordingStream:
        """The open display recording stream (for anything this class does not wrap)."""
        if self._rec is None:
            raise RuntimeError("recorder is not open (use it as a context manager or call open())")
        return self._rec

    def _live_sink(self) -> tuple[Any | None, str]:
        p = self.params
        if self.connect_url is not None or p.live_mode == "connect":
            url = self.connect_url if self.connect_url is not None else p.connect_url
            # A GrpcSink to nothing buffers silently and makes every flush raise later: check first.
            host, port = _url_address(url)
            if not _port_open(host, port):
                return None, f"no viewer or server at {url}, not streaming live"
            self.live_url = url
            return rr.GrpcSink(url), f"live: streaming to {url}"
        if p.live_mode == "serve":
            url = f"rerun+http://{_host(p.bind_ip)}:{p.port}/proxy"
            self.live_url = url
            sink = rr.GrpcServerSink(bind_ip=p.bind_ip, port=p.port, server_memory_limit=p.server_memory_limit)
            return sink, f"live: serving on {url}; view with `rerun --connect {url}`"
        if not has_display():
            return None, "no display ($DISPLAY/$WAYLAND_DISPLAY unset), no viewer spawned"
        url = f"rerun+http://{_host(p.bind_ip)}:{p.port}/proxy"
        if not _port_open(p.bind_ip, p.port):
            self.viewer_process = self._spawn_viewer()
            if not _wait_port(p.bind_ip, p.port, p, self.viewer_process):
                if self.viewer_process.poll() is None:  # started here, useless: stop it
                    self.viewer_process.terminate()
                    self.viewer_process.wait(p.spawn_timeout_s)
                return None, f"viewer did not come up on {url} within {p.spawn_timeout_s:g} s"
            note = f"live: spawned viewer (pid {self.viewer_process.pid}) on {url}"
        else:
            note = f"live: a viewer already listens on {url}, streaming to it"
        self.live_url = url
        return rr.GrpcSink(url), note

    def _spawn_viewer(self) -> subprocess.Popen[bytes]:
        p = self.params
        cmd = [str(rerun_executable()), "--bind", p.bind_ip, "--port", str(p.port),
               "--memory-limit", p.viewer_memory_limit, "--server-memory-limit", p.server_memory_limit,
               "--expect-data-soon"]
        # Own session: the viewer outlives the run (it is the user's window), like rr.spawn().
        return subprocess.Popen(cmd, stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
                                stderr=subprocess.DEVNULL, start_new_session=True)

    # --------------------------------------------------------------------------------- logging
    def log_time_block(self, entity: str, t0_s: float, fs_hz: float, data: np.ndarray,
                       channel_names: Sequence[str]) -> int:
        """Log a block of sampled channels, decimated for display (and at full rate if ``record_raw``).

        Parameters
        ----------
        entity
            Entity path, e.g. :data:`bench.recording.blueprint.LEG_ACCELEROMETERS`.
        t0_s
            Time of the block's first sample [s], on the sample grid (``t0_s * fs_hz`` an integer).
        fs_hz
            Sample rate [Hz].
        data
            Samples (n_ch, n) (or (n,) for one channel), SI units.
        channel_names
            One name per channel (the series names in the plot); fixed per entity.

        Returns
        -------
        int
            Number of samples per channel kept for display.
        """
        rec = self.recording
        entity = _entity(entity)
        x = np.asarray(data, dtype=float)
        if x.ndim == 1:
            x = x[None, :]
        if x.ndim != 2 or x.shape[1] == 0:
            raise ValueError(f"data for {entity!r} must be (n_ch, n) with n > 0, got shape {np.shape(data)}")
        if not np.all(np.isfinite(x)):
            raise ValueError(f"data for {entity!r} holds NaN or inf")
        names = tuple(str(c) for c in channel_names)
        if len(names) != x.shape[0]:
            raise ValueError(f"{entity!r}: {len(names)} channel names for {x.shape[0]} channels")
        known = self._channels.get(entity)
        if known is None:
            rec.log(entity, rr.SeriesLines(names=list(names)), static=True)
            self._channels[entity] = names
        elif known != names:
            raise ValueError(f"{entity!r}: channel names {names} differ from the first block's {known}")
        i0 = block_start_index(t0_s, fs_hz)
        n = x.shape[1]
        keep = display_indices(i0, n, self.params.display_decimation)
        if keep.size:
            pending = self._pending.setdefault(entity, ([], []))
            pending[0].append(sample_times_ns(i0 + keep, fs_hz))
            pending[1].append(x[:, keep].T)
            rows = sum(len(t) for t in pending[0])
            if rows >= self.params.display_batch_s * fs_hz / self.params.display_decimation:
                self._send_pending(entity)
        if self._raw is not None:
            raw_entity = f"{bp.RAW}/{entity}"
            if raw_entity not in self._raw_channels:
                self._raw.log(raw_entity, rr.SeriesLines(names=list(names)), static=True)
                self._raw_channels.add(raw_entity)
            self._raw.send_columns(
                raw_entity,
                indexes=[rr.TimeColumn(bp.TIMELINE, duration=sample_times_ns(i0 + np.arange(n), fs_hz))],
                columns=rr.Scalars.columns(scalars=x.T))
        self._t_last_s = max(self._t_last_s, (i0 + n - 1) / fs_hz)
        return int(keep.size)

    def _send_pending(self, entity: str) -> None:
        times, values = self._pending.pop(entity)
        self.recording.send_columns(entity, indexes=[rr.TimeColumn(bp.TIMELINE, duration=np.concatenate(times))],
                                    columns=rr.Scalars.columns(scalars=np.concatenate(values)))

    def flush_display(self) -> None:
        """Send the display samples and poses still held back for batching (``display_batch_s``)."""
        for entity in list(self._pending):
            self._send_pending(entity)
        self._send_poses()

    def log_scalar(self, entity: str, t_s: float, value: float | Sequence[float]) -> None:
        """Log one value (or one value per channel) at ``t_s`` [s], e.g. an estimator statistic.

        For low-rate values only (one ``log`` call each); sample streams go through :meth:`log_time_block`.
        """
        v = np.atleast_1d(np.asarray(value, dtype=float))
        if v.ndim != 1 or not np.all(np.isfinite(v)):
            raise ValueError(f"value for {entity!r} must be a finite number or 1-D sequence, got {value!r}")
        self._set_time(t_s)
        self.recording.log(_entity(entity), rr.Scalars(v))

    def log_text(self, text: str, *, level: str = "INFO", t_s: float | None = None,
                 entity: str = bp.EVENTS) -> None:
        """Log an event line (run started, node lost, gap in a stream, ...) at ``t_s`` [s].

        ``level`` is a Rerun text-log level ("TRACE", "DEBUG", "INFO", "WARN", "ERROR", "CRITICAL");
        ``t_s`` None means the latest time logged so far.
        """
        levels = ("TRACE", "DEBUG", "INFO", "WARN", "ERROR", "CRITICAL")
        if level not in levels:
            raise ValueError(f"level must be one of {levels}, got {level!r}")
        self._set_time(self._t_last_s if t_s is None else t_s)
        self.recording.log(_entity(entity), rr.TextLog(str(text), level=level))

    def log_platform_geometry(self, platform_half_size_m: np.ndarray, platform_home_m: np.ndarray,
                              casing_half_size_m: np.ndarray, casing_offset_m: np.ndarray,
                              base_points_m: np.ndarray, top_points_m: np.ndarray) -> None:
        """Log the static shapes of the 3-D view (once, before the first pose).

        Parameters
        ----------
        platform_half_size_m
            Half sizes (3,) of the platform box [m].
        platform_home_m
            Platform centre at rest (3,), in the floor frame [m].
        casing_half_size_m, casing_offset_m
            Half sizes (3,) of the meter casing box and its centre in the platform frame (3,) [m].
        base_points_m
            Floor-side leg joints (6, 3), floor frame [m].
        top_points_m
            Platform-side leg joints (6, 3), platform frame [m].
        """
        g = {
            "platform_half_size": _vec(platform_half_size_m, (3,), "platform_half_size_m"),
            "home": _vec(platform_home_m, (3,), "platform_home_m"),
            "casing_half_size": _vec(casing_half_size_m, (3,), "casing_half_size_m"),
            "casing_offset": _vec(casing_offset_m, (3,), "casing_offset_m"),
            "base": _vec(base_points_m, (6, 3), "base_points_m"),
            "top": _vec(top_points_m, (6, 3), "top_points_m"),
        }
        if np.any(g["platform_half_size"] <= 0) or np.any(g["casing_half_size"] <= 0):
            raise ValueError("box half sizes must be > 0")
        rec = self.recording
        self._geometry = g
        rec.log(bp.PLATFORM_BASE, rr.Points3D(g["base"], radii=rr.Radius.ui_points(4.0)), static=True)
        rec.log(bp.PLATFORM_TOP, rr.Boxes3D(half_sizes=[g["platform_half_size"]], colors=[(120, 120, 160)],
                                            labels=["platform"]), static=True)
        rec.log(bp.PLATFORM_CASING, rr.Transform3D(translation=g["casing_offset"]), static=True)
        rec.log(bp.PLATFORM_CASING, rr.Boxes3D(half_sizes=[g["casing_half_size"]], colors=[(220, 160, 60)],
                                               labels=["meter casing"]), static=True)
        # The rest pose, temporal (static data would shadow every later pose).
        self._queue_pose(np.array([0.0]), np.zeros((1, 3)), np.zeros((1, 3)), None)
        self._send_poses()

    def log_platform_pose(self, t_s: float | np.ndarray, position_m: np.ndarray, rotation_rad: np.ndarray,
                          leg_endpoints_m: np.ndarray | None = None) -> int:
        """Log platform poses, thinned to ``pose_rate_hz`` (first pose of each 1/rate interval).

        Parameters
        ----------
        t_s
            Time [s], scalar or (n,) non-decreasing.
        position_m
            Platform displacement from its rest pose (3,) or (n, 3) [m].
        rotation_rad
            Small rotation angles (theta_x, theta_y, theta_z) (3,) or (n, 3) [rad] (a rotation vector).
        leg_endpoints_m
            Leg ends (6, 2, 3) or (n, 6, 2, 3) [m] (floor end, platform end), floor frame; None to draw
            the legs from :meth:`log_platform_geometry`'s joints and the pose.

        Displacement, rotation and leg motion are drawn ``pose_exaggeration`` times larger (about the
        rest pose of :meth:`log_platform_geometry`). Returns the number of poses logged.
        """
        t = np.atleast_1d(np.asarray(t_s, dtype=float))
        n = t.size
        if t.ndim != 1 or not np.all(np.isfinite(t)) or np.any(np.diff(t) < 0):
            raise ValueError("t_s must be finite and non-decreasing")
        pos = _vec(position_m, (n, 3), "position_m")
        rot = _vec(rotation_rad, (n, 3), "rotation_rad")
        legs = None if leg_endpoints_m is None else _vec(leg_endpoints_m, (n, 6, 2, 3), "leg_endpoints_m")
        if legs is None and self._geometry is None:
            raise ValueError("no leg_endpoints_m and no log_platform_geometry() yet: cannot draw the legs")
        bins = np.floor(t * self.params.pose_rate_hz + POSE_BIN_TOL).astype(np.int64)
        new = np.flatnonzero((bins > self._last_pose_bin) & np.r_[True, bins[1:] != bins[:-1]])
        if new.size == 0:
            return 0
        self._last_pose_bin = int(bins[new[-1]])
        self._queue_pose(t[new], pos[new], rot[new], None if legs is None else legs[new])
        if sum(len(q[0]) for q in self._pending_poses) >= self.params.display_batch_s * self.params.pose_rate_hz:
            self._send_poses()
        self._t_last_s = max(self._t_last_s, float(t[-1]))
        return int(new.size)

    def _queue_pose(self, t: np.ndarray, pos: np.ndarray, rot: np.ndarray, legs: np.ndarray | None) -> None:
        """Hold poses for :meth:`_send_poses` (one chunk per batch; drawn legs or given legs per batch)."""
        if self._pending_poses and (self._pending_poses[-1][3] is None) != (legs is None):
            self._send_poses()
        self._pending_poses.append((t, pos, rot, legs))

    def _send_poses(self) -> None:
        """Send the held poses: platform transforms and leg strips, exaggerated about the rest pose."""
        if not self._pending_poses:
            return
        batch = self._pending_poses
        self._pending_poses = []
        t, pos, rot = (np.concatenate([b[i] for b in batch]) for i in range(3))
        k = self.params.pose_exaggeration
        g = self._geometry
        home = np.zeros(3) if g is None else g["home"]
        if batch[0][3] is None:
            assert g is not None
            top = home + k * pos[:, None, :] + np.einsum("nij,lj->nli", rotation_matrix(k * rot), g["top"])
            strips = np.stack([np.broadcast_to(g["base"], top.shape), top], axis=2)
        else:
            strips = np.concatenate([b[3] for b in batch])
            if g is not None:
                rest = np.stack([g["base"], home + g["top"]], axis=1)
                strips = rest + k * (strips - rest)
        rec = self.recording
        m = t.size
        times = [rr.TimeColumn(bp.TIMELINE, duration=_seconds_to_ns(t))]
        rec.send_columns(bp.PLATFORM_TOP, indexes=times, columns=rr.Transform3D.columns(
            translation=home + k * pos, quaternion=rotation_vector_to_quaternion(k * rot)))
        rec.send_columns(bp.PLATFORM_LEGS, indexes=times, columns=rr.LineStrips3D.columns(
            strips=strips.reshape(m * 6, 2, 3)).partition([6] * m))

    def log_spectrum(self, entity: str, f_hz: np.ndarray, values: np.ndarray, kind: str = "psd",
                     model: tuple[np.ndarray, np.ndarray] | None = None, *,
                     channel_names: Sequence[str] | None = None, t_s: float | None = None,
                     unit: str = "") -> None:
        """Log a spectrum estimate (replacing the previous one) and its model curve, at ``t_s`` [s].

        Parameters
        ----------
        entity
            Spectrum entity, e.g. ``"tf/y_cor_a_y"`` (logged under ``spectra/``; one 2-D view each).
        f_hz
            Frequency grid (n_f,) [Hz]; only ``spectrum_f_min_hz <= f <= spectrum_f_max_hz`` is drawn.
        values
            (n_f,) or (n_curves, n_f): one-sided PSD [unit^2/Hz] ("psd", drawn as 10 log10), transfer
            function, complex or magnitude ("tf_mag", drawn as 20 log10 |H|), or coherence 0..1.
        kind
            "psd", "tf_mag" or "coherence".
        model
            ``(f_model, values_model)``, same kind and curve count; re-logged only when it changes.
        channel_names
            Curve labels (default ``entity``'s leaf, numbered).
        t_s
            Time of the update [s] (the end of the last Welch segment); None: latest time logged so far.
        unit
            Reference unit of the dB levels for the grid label, e.g. "(m/s²)²/Hz".
        """
        if kind not in SPECTRUM_KINDS:
            raise ValueError(f"kind must be one of {SPECTRUM_KINDS}, got {kind!r}")
        entity = _entity(entity)
        f, y = self._spectrum_curves(entity, f_hz, values, kind, "values")
        names = _curve_names(entity, y.shape[0], channel_names)
        self._set_time(self._t_last_s if t_s is None else t_s)
        rec = self.recording
        p = self.params
        base = bp.spectrum_view_origin(entity)
        colors = PALETTE[np.arange(y.shape[0]) % len(PALETTE)]
        rec.log(f"{base}/estimate", rr.LineStrips2D(
            spectrum_strips(f, y, p.spectrum_decade_width_db), colors=colors, labels=names,
            radii=rr.Radius.ui_points(1.2), draw_order=20.0))
        extent = [f.min(), f.max(), y.min(), y.max()]
        if model is not None:
            fm_in, vm_in = model
            fm, ym = self._spectrum_curves(entity, fm_in, vm_in, kind, "model")
            if ym.shape[0] != y.shape[0]:
                raise ValueError(f"{entity!r}: model has {ym.shape[0]} curves, values {y.shape[0]}")
            previous = self._models.get(entity)
            if previous is None or not (np.array_equal(previous[0], fm) and np.array_equal(previous[1], ym)):
                light = (colors + MODEL_LIGHTEN * (255 - colors.astype(float))).astype(np.uint8)
                rec.log(f"{base}/model", rr.LineStrips2D(
                    spectrum_strips(fm, ym, p.spectrum_decade_width_db), colors=light,
                    labels=[f"{n} (model)" for n in names], show_labels=False,
                    radii=rr.Radius.ui_points(0.8), draw_order=30.0))
                self._models[entity] = (fm, ym)
            extent = [min(extent[0], fm.min()), max(extent[1], fm.max()),
                      min(extent[2], ym.min()), max(extent[3], ym.max())]
        self._update_grid(base, kind, extent, unit)

    def _spectrum_curves(self, entity: str, f_hz: np.ndarray, values: np.ndarray, kind: str,
                         what: str) -> tuple[np.ndarray, np.ndarray]:
        f = np.asarray(f_hz, dtype=float)
        v = np.asarray(values)
        if v.ndim == 1:
            v = v[None, :]
        if f.ndim != 1 or v.ndim != 2 or v.shape[1] != f.size:
            raise ValueError(f"{entity!r} {what}: f_hz (n_f,) and values (n_curves, n_f) do not match: "
                             f"{np.shape(f_hz)} vs {np.shape(values)}")
        if not (np.all(np.isfinite(f)) and np.all(np.isfinite(v))):
            raise ValueError(f"{entity!r} {what}: NaN or inf in f_hz or values")
        if np.iscomplexobj(v) and kind != "tf_mag":
            raise ValueError(f"{entity!r} {what}: complex values are only valid for kind 'tf_mag'")
        if kind == "psd" and np.any(v < 0):
            raise ValueError(f"{entity!r} {what}: a PSD cannot be negative")
        if kind == "coherence" and (np.any(v < 0) or np.any(v > 1 + 1e-9)):
            raise ValueError(f"{entity!r} {what}: coherence must lie in 0..1")
        p = self.params
        band = (f >= p.spectrum_f_min_hz) & (f <= p.spectrum_f_max_hz) & (f > 0)
        if np.count_nonzero(band) < 2:
            raise ValueError(f"{entity!r} {what}: fewer than 2 frequencies within "
                             f"{p.spectrum_f_min_hz:g}..{p.spectrum_f_max_hz:g} Hz")
        levels = spectrum_levels(v[:, band], kind, p.spectrum_dynamic_range_db, p.coherence_height_db)
        return f[band], levels

    def _update_grid(self, base: str, kind: str, extent: Sequence[float], unit: str) -> None:
        """(Re)draw the static grid of a spectrum view when its data range has grown."""
        p = self.params
        f_lo = 10.0 ** np.floor(np.log10(extent[0]) + 1e-9)
        f_hi = 10.0 ** np.ceil(np.log10(extent[1]) - 1e-9)
        if kind == "coherence":
            step, y_lo, y_hi = 0.25 * p.coherence_height_db, 0.0, p.coherence_height_db
        else:
            step = _grid_steps(max(extent[3] - extent[2], 1.0))
            y_lo, y_hi = step * np.floor(extent[2] / step), step * np.ceil(extent[3] / step)
        old = self._grids.get(base)
        if old is not None:
            f_lo, f_hi, y_lo, y_hi = min(old[0], f_lo), max(old[1], f_hi), min(old[2], y_lo), max(old[3], y_hi)
            if (f_lo, f_hi, y_lo, y_hi) == old:
                return
        self._grids[base] = (f_lo, f_hi, y_lo, y_hi)
        w = p.spectrum_decade_width_db
        x_lo, x_hi = w * np.log10(f_lo), w * np.log10(f_hi)
        strips, colors, tick_pos, tick_text = [], [], [], []
        for d in range(round(np.log10(f_lo)), round(np.log10(f_hi)) + 1):
            for mult in range(1, 10):
                f = mult * 10.0 ** d
                if f > f_hi * (1 + 1e-9):
                    break
                x = w * np.log10(f)
                strips.append([[x, -y_lo], [x, -y_hi]])
                colors.append(DECADE_COLOR if mult == 1 else GRID_COLOR)
                if mult == 1:
                    tick_pos.append([x, -y_lo + 0.03 * (y_hi - y_lo)])
                    tick_text.append(_hz_label(f))
        n_lines = round((y_hi - y_lo) / step)
        for i in range(n_lines + 1):
            y = y_lo + i * step
            strips.append([[x_lo, -y], [x_hi, -y]])
            colors.append(GRID_COLOR)
            tick_pos.append([x_lo, -y])
            if kind == "coherence":
                tick_text.append(f"γ² {y / p.coherence_height_db:g}")
            else:
                tick_text.append(f"{y:g} dB" + (f" re {unit}" if unit and i == n_lines else ""))
        rec = self.recording
        rec.log(f"{base}/grid", rr.LineStrips2D(strips, colors=colors, radii=rr.Radius.ui_points(0.5),
                                                draw_order=0.0), static=True)
        rec.log(f"{base}/grid/ticks", rr.Points2D(tick_pos, labels=tick_text, show_labels=True,
                                                  radii=rr.Radius.ui_points(0.1), colors=[DECADE_COLOR],
                                                  draw_order=1.0), static=True)

    def _set_time(self, t_s: float) -> None:
        if not (np.isfinite(t_s) and t_s >= 0):
            raise ValueError(f"t_s must be a finite time >= 0 [s], got {t_s!r}")
        self.recording.set_time(bp.TIMELINE, duration=np.timedelta64(round(float(t_s) * 1e9), "ns"))
        self._t_last_s = max(self._t_last_s, float(t_s))


def _entity(path: str) -> str:
    if not isinstance(path, str) or not path.strip("/"):
        raise ValueError(f"entity path must be a non-empty string, got {path!r}")
    return path.strip("/")


def _vec(value: Any, shape: tuple[int, ...], name: str) -> np.ndarray:
    a = np.asarray(value, dtype=float)
    if a.shape != shape:
        if a.shape == shape[1:] and shape[0] == 1:
            a = a[None]
        else:
            raise ValueError(f"{name} must have shape {shape} (or {shape[1:]} for one pose), got {a.shape}")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{name} holds NaN or inf")
    return a


def _curve_names(entity: str, n: int, names: Sequence[str] | None) -> list[str]:
    if names is None:
        leaf = entity.rsplit("/", 1)[-1]
        return [leaf] if n == 1 else [f"{leaf} {i + 1}" for i in range(n)]
    out = [str(x) for x in names]
    if len(out) != n:
        raise ValueError(f"{entity!r}: {len(out)} channel names for {n} curves")
    return out


def _host(ip: str) -> str:
    return f"[{ip}]" if ":" in ip else ip


def _url_address(url: str) -> tuple[str, int]:
    parts = urlsplit(url)
    if not parts.hostname:
        raise ValueError(f"no host in URL {url!r}")
    return parts.hostname, parts.port or DEFAULT_GRPC_PORT


def _port_open(ip: str, port: int) -> bool:
    try:
        with socket.create_connection((ip, port), timeout=0.2):
            return True
    except OSError:
        return False


def _wait_port(ip: str, port: int, p: RerunParams, proc: subprocess.Popen[bytes]) -> bool:
    deadline = time.monotonic() + p.spawn_timeout_s
    while time.monotonic() < deadline:
        if _port_open(ip, port):
            # The viewer opens its port before its window: one that cannot open a window dies just after.
            time.sleep(p.spawn_settle_s)
            return proc.poll() is None
        if proc.poll() is not None:
            return False
        time.sleep(p.spawn_poll_s)
    return False
