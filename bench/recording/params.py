"""Parameters of the Rerun layer (``[rerun]``), in a module of its own so the config does not import rerun."""

from __future__ import annotations

import ipaddress
from dataclasses import dataclass
from typing import Any

import numpy as np

from paramdoc import documented, param

LIVE_MODES = ("spawn", "connect", "serve")
URL_SCHEMES = ("rerun://", "rerun+http://", "rerun+https://")


@documented
@dataclass(frozen=True)
class RerunParams:
    """The Rerun layer (bench/recording/view.py): what is shown, at which rate, and where it goes.

    Display only: nothing here changes a measured number.
    """

    display_decimation: int = param(
        48, "-",
        "Display decimation D: of each 24 kHz stream keep the samples whose absolute index is a multiple "
        "of D (24 kHz / 48 = 500 Hz display rate). Plain subsampling, no anti-alias filter: the display "
        "aliases content above 250 Hz (the spectra views show the full band). 48 keeps a full campaign's "
        "run.rrd near 70 MB; D = 12 (2 kHz, above the 1-550 Hz excitation band) is four times that.",
    )
    display_batch_s: float = param(
        0.1, "s",
        "Display samples of each stream, and platform poses, are held back and sent once they span this "
        "long: each send is one Rerun chunk with ~1 kB overhead, so 10 ms blocks sent one by one double the "
        "file size, and each send costs ~0.2-1 ms of CPU. It is also the added live latency. 0 sends each block.",
    )
    record_raw: bool = param(
        False, "",
        'Also write the full-rate streams (send_columns) to "<run>.raw.rrd" beside the .rrd, same recording '
        "id, entity paths under /raw/ (open both files together to merge them). Needs an .rrd path.",
    )
    pose_rate_hz: float = param(
        100.0, "Hz",
        "Rate of the platform pose (3-D view transforms and leg strips); the first pose of each 1/rate "
        "interval of the run's time is kept.",
    )
    pose_exaggeration: float = param(
        1000.0, "-",
        "Scale factor of the platform's displacement and rotation in the 3-D view: the shaker moves the "
        "platform by micrometres, invisible at true scale.",
    )
    time_window_s: float = param(
        2.0, "s", "Time series views show this window before the time cursor; 0 shows the whole run."
    )
    spectrum_f_min_hz: float = param(
        1.0, "Hz", "Lower end of the frequency band drawn in the spectrum views (a log axis: must be > 0)."
    )
    spectrum_f_max_hz: float = param(1000.0, "Hz", "Upper end of the frequency band drawn.")
    spectrum_decade_width_db: float = param(
        40.0, "dB",
        "Horizontal length of one frequency decade in the 2-D spectrum views, in dB units: the views keep "
        "a 1:1 aspect, so this sets the plot's aspect ratio.",
    )
    spectrum_dynamic_range_db: float = param(
        160.0, "dB", "Values more than this below the curve's maximum are drawn at that floor."
    )
    coherence_height_db: float = param(100.0, "dB", "Height of coherence 0..1 in dB units of the same views.")
    live_mode: str = param(
        "spawn", "",
        'Live sink when live viewing is asked for: "spawn" a native viewer (needs $DISPLAY or '
        "$WAYLAND_DISPLAY; without one the run only records to the file and says how to open it), "
        '"connect" to a running viewer or server at connect_url, or "serve" an in-process gRPC server on '
        "bind_ip:port that a viewer can connect to later (works headless).",
    )
    connect_url: str = param(
        "rerun+http://127.0.0.1:9876/proxy", "",
        'gRPC address for "connect" mode (a viewer started with `rerun --bind 127.0.0.1 --port 9876`).',
    )
    bind_ip: str = param(
        "127.0.0.1", "",
        "Address the spawned viewer and the served gRPC server bind: loopback only (127.x.x.x or ::1).",
    )
    port: int = param(9876, "-", "Port of the spawned viewer or the served gRPC server.")
    viewer_memory_limit: str = param(
        "2GB", "",
        'Memory limit of the spawned viewer (oldest data dropped beyond it), Rerun syntax e.g. "2GB", "50%".',
    )
    server_memory_limit: str = param(
        "1GiB", "",
        "Memory limit of the gRPC server buffer for late-joining viewers (served or spawned), Rerun syntax.",
    )
    spawn_timeout_s: float = param(10.0, "s", "How long to wait for a spawned viewer to accept connections.")
    spawn_poll_s: float = param(0.05, "s", "How often to poll a spawned viewer's port.")
    spawn_settle_s: float = param(
        0.5, "s", "How long a spawned viewer must stay alive after opening its port to count as up (a viewer "
        "that cannot open a window opens its port, then dies).")
    flush_timeout_s: float = param(10.0, "s", "How long closing the recorder waits for the sinks to take all data.")

    def __post_init__(self) -> None:
        if isinstance(self.display_decimation, bool) or not isinstance(self.display_decimation, int) \
                or self.display_decimation < 1:
            raise ValueError(f"display_decimation must be an integer >= 1, got {self.display_decimation!r}")
        if not (isinstance(self.display_batch_s, int | float) and np.isfinite(self.display_batch_s)
                and self.display_batch_s >= 0):
            raise ValueError(f"display_batch_s must be >= 0, got {self.display_batch_s!r}")
        if not isinstance(self.record_raw, bool):
            raise ValueError(f"record_raw must be a bool, got {self.record_raw!r}")
        for name in ("pose_rate_hz", "pose_exaggeration", "spectrum_f_min_hz", "spectrum_decade_width_db",
                     "spectrum_dynamic_range_db", "coherence_height_db", "spawn_timeout_s", "spawn_poll_s", "spawn_settle_s",
                     "flush_timeout_s"):
            _check_positive(name, getattr(self, name))
        if not (np.isfinite(self.time_window_s) and self.time_window_s >= 0):
            raise ValueError(f"time_window_s must be >= 0, got {self.time_window_s!r}")
        _check_positive("spectrum_f_max_hz", self.spectrum_f_max_hz)
        if self.spectrum_f_max_hz <= self.spectrum_f_min_hz:
            raise ValueError(f"spectrum_f_max_hz must exceed spectrum_f_min_hz = {self.spectrum_f_min_hz!r}, "
                             f"got {self.spectrum_f_max_hz!r}")
        if self.live_mode not in LIVE_MODES:
            raise ValueError(f"live_mode must be one of {LIVE_MODES}, got {self.live_mode!r}")
        _check_url("connect_url", self.connect_url)
        try:
            loopback = ipaddress.ip_address(self.bind_ip).is_loopback
        except ValueError:
            loopback = False
        if not loopback:
            raise ValueError(f"bind_ip must be a loopback address (127.x.x.x or ::1), got {self.bind_ip!r}")
        if isinstance(self.port, bool) or not isinstance(self.port, int) or not 1 <= self.port <= 65535:
            raise ValueError(f"port must be an integer in 1..65535, got {self.port!r}")
        for name in ("viewer_memory_limit", "server_memory_limit"):
            value = getattr(self, name)
            if not isinstance(value, str) or not value.strip():
                raise ValueError(f"{name} must be a non-empty string such as '2GB' or '50%', got {value!r}")



def _check_positive(name: str, value: Any) -> None:
    if isinstance(value, bool) or not isinstance(value, int | float) or not (np.isfinite(value) and value > 0):
        raise ValueError(f"{name} must be a finite number > 0, got {value!r}")


def _check_url(name: str, url: Any) -> None:
    if not isinstance(url, str) or not url.startswith(URL_SCHEMES):
        raise ValueError(f"{name} must start with one of {URL_SCHEMES}, got {url!r}")
