"""Entity paths of the bench's Rerun recording and its saved layout (blueprint).

One place names every entity the bench logs, so the logging code (:mod:`bench.recording.view`) and the
views agree. All streams are on one timeline, :data:`TIMELINE` (a duration, the run's time in s).

Layout (three tabs):

* **Platform**: the platform pose in 3-D (platform box, meter casing box at its offset, six legs;
  displacement exaggerated, see ``[rerun] pose_exaggeration``) over the event log; beside them time
  series of the controller's coil current drive [A], the six leg accelerometers and of the casing
  accelerations at the meter origin (Section 4.1: linear a_x, a_y, a_z [m/s^2] and angular alpha_Rx, alpha_Ry, alpha_Rz [rad/s^2] in two plots, their units
  differ).
* **Meter**: sensor signals s1, s2 and y_act = (s1 - s2)/2, y_cor = (s1 + s2)/2 [m], drive moment M_act
  [N m], phase difference Delta-phi [rad], mass flow [kg/s], and estimator statistics.
* **Spectra**: one 2-D view per spectrum entity (PSDs, transfer-function magnitudes, coherence), each
  with its estimate, the model curve and a drawn grid (see :func:`bench.recording.view.spectrum_strips`).

Why 2-D line strips for spectra: in Rerun 0.41 a ``TimeSeriesView`` always plots against the time
cursor's timeline, so a spectrum cannot be a series over frequency; a ``BarChart`` (it accepts an
abscissa) fills every bin from 0 to its value, which hides overlapping estimate and model curves. A
``LineStrips2D`` of (log10 f, level in dB) per update in a ``Spatial2DView`` draws real log-frequency
curves, is replaced at each Welch average (latest-at the time cursor, so scrubbing back shows earlier
averages), and carries per-curve labels and colours; the price is a grid drawn by the bench, since 2-D
views have no axes.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING

if TYPE_CHECKING:  # the entity names need no rerun: the dataflow graph and the CLI import them
    import rerun.blueprint as rrb

#: The run's time axis [s], a Rerun duration timeline.
TIMELINE = "time"

# --- entity paths (no leading slash) ---
EVENTS = "bench/events"
PLATFORM = "platform"
PLATFORM_BASE = "platform/base"
PLATFORM_TOP = "platform/top"
PLATFORM_CASING = "platform/top/casing"
PLATFORM_LEGS = "platform/legs"
SIGNALS = "signals"
LEG_ACCELEROMETERS = "signals/legs"
COIL_DRIVE = "signals/controller/drive"
CASING_LINEAR = "signals/casing/linear"
CASING_ANGULAR = "signals/casing/angular"
SENSORS = "signals/meter/sensors"
ACT_COR = "signals/meter/act_cor"
DRIVE = "signals/meter/drive"
PHASE = "signals/meter/phase"
FLOW = "signals/meter/flow"
CASING_MEASURED_LINEAR = "signals/meter/casing_accelerometers/linear"
CASING_MEASURED_ANGULAR = "signals/meter/casing_accelerometers/angular"
STATS = "stats"
SPECTRA = "spectra"
#: Full-rate copies of the streams (``[rerun] record_raw``) live under this prefix, in their own file.
RAW = "raw"

#: Spectrum entities of the estimator's partial PSDs (under :data:`SPECTRA`).
PSD_CASING = "psd/casing"
PSD_ACT_COR = "psd/act_cor"

#: Spectrum entities (under :data:`SPECTRA`) given a view by default: the PSDs of Fig. 9/10 and the
#: dominant transmissibilities of Fig. 8 (T_{y_cor,a_y}, T_{y_cor,alpha_Rx}, T_{y_act,alpha_Rz}).
DEFAULT_SPECTRUM_VIEWS: tuple[str, ...] = (
    "psd/casing",
    "psd/act_cor",
    "tf/y_cor_a_y",
    "tf/y_cor_alpha_Rx",
    "tf/y_act_alpha_Rz",
    "coherence/dominant",
)


def _series(origin: str, name: str, time_window_s: float) -> rrb.TimeSeriesView:
    import rerun.blueprint as rrb

    ranges = None
    if time_window_s > 0:
        ranges = rrb.VisibleTimeRange(
            TIMELINE,
            start=rrb.TimeRangeBoundary.cursor_relative(seconds=-time_window_s),
            end=rrb.TimeRangeBoundary.cursor_relative(),
        )
    return rrb.TimeSeriesView(origin=f"/{origin}", name=name, time_ranges=ranges)


def spectrum_view_origin(entity: str) -> str:
    """The entity path of spectrum ``entity`` (e.g. ``"psd/casing"`` -> ``"spectra/psd/casing"``)."""
    return f"{SPECTRA}/{entity.strip('/')}"


def build_blueprint(
    spectrum_views: Sequence[str] = DEFAULT_SPECTRUM_VIEWS, time_window_s: float = 2.0
) -> rrb.Blueprint:
    """The bench's default layout.

    Parameters
    ----------
    spectrum_views
        Spectrum entities (as passed to :meth:`bench.recording.view.RerunRecorder.log_spectrum`), one 2-D
        view each, in this order.
    time_window_s
        Time series views show this window before the time cursor [s]; 0 shows the whole run.
    """
    import rerun.blueprint as rrb

    if time_window_s < 0:
        raise ValueError(f"time_window_s must be >= 0, got {time_window_s!r}")
    platform = rrb.Horizontal(
        rrb.Vertical(
            rrb.Spatial3DView(origin=f"/{PLATFORM}", name="Platform pose (exaggerated)"),
            rrb.TextLogView(origin=f"/{EVENTS}", name="Events"),
            row_shares=[3, 1],
        ),
        rrb.Vertical(
            _series(COIL_DRIVE, "Coil current drive [A]", time_window_s),
            _series(LEG_ACCELEROMETERS, "Leg accelerometers [m/s²]", time_window_s),
            _series(CASING_LINEAR, "Casing a_x, a_y, a_z [m/s²]", time_window_s),
            _series(CASING_ANGULAR, "Casing α_Rx, α_Ry, α_Rz [rad/s²]", time_window_s),
        ),
        name="Platform",
    )
    meter = rrb.Grid(
        _series(SENSORS, "Sensors s1, s2 [m]", time_window_s),
        _series(ACT_COR, "y_act, y_cor [m]", time_window_s),
        _series(DRIVE, "Drive moment [N m]", time_window_s),
        _series(PHASE, "Δφ [rad]", time_window_s),
        _series(FLOW, "Mass flow [kg/s]", time_window_s),
        _series(CASING_MEASURED_LINEAR, "Casing accelerometers a_x, a_y, a_z [m/s²]", time_window_s),
        _series(CASING_MEASURED_ANGULAR, "Casing accelerometers α_Rx, α_Ry, α_Rz [rad/s²]", time_window_s),
        rrb.TimeSeriesView(origin=f"/{STATS}", name="Estimator"),
        grid_columns=2,
        name="Meter",
    )
    views = [rrb.Spatial2DView(origin=f"/{spectrum_view_origin(v)}", name=v) for v in spectrum_views]
    spectra = rrb.Grid(*views, grid_columns=3 if len(views) > 4 else 2, name="Spectra")
    return rrb.Blueprint(rrb.Tabs(platform, meter, spectra), collapse_panels=False)
