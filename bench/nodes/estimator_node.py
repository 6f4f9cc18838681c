"""The estimator node (``bench estimator``): aligns the measured streams and runs the estimator stage.

Subscribes to its inputs in the dataflow graph: ``platform/accelerometers``, ``meter/sensors``,
``meter/drive`` and ``meter/phase`` (every block validated for channels and sample rate by its
subscriber). Per run it keeps the blocks of each
stream in arrival order until every part of the next range ``[a, b)`` of the ``block_size`` grid (``b``
the next multiple of ``block_size``, or the run's end) is there: the accelerometers, the sensors, and
with the drive on the drive and the Delta-phi outputs of that range (indices ``ceil(a / d) ..
ceil(b / d) - 1`` of the phase stream, ``d`` = output decimation). Then it calls
``EstimatorStage.process`` with the arrays of that range, so the result depends neither on how the
streams' blocks interleave nor on how each stream is cut into blocks (the accelerometers come in the
controller's loop blocks, the meter's streams in ``block_size`` blocks).

Every :data:`PSD_EVERY_AVERAGES` Welch averages (and at the end) it publishes the diagonal of the partial
cross-spectral matrix on ``estimator/psd`` (a block whose sample axis is frequency: column ``b`` is at
``b * df_hz``, header ``df_hz``, ``averages``; ``first_sample`` counts columns over the stream so the
order checks hold). At the end of the run it reports ``done`` and serves the
:class:`~bench.runs.stages.EstimatorResult`: the whole of it as one block on the queryable
``estimator/result`` (:func:`encode_result`), its scalars as JSON on ``cmd/result``; in the broadband
run the periodic FRF as a second block on the same queryable with ``"part": "frf"``
(:mod:`bench.nodes.frf_codec`); in a Table 2 multi-sine run the casing accelerations' line amplitudes
with ``"part": "lines"`` (:mod:`bench.nodes.lines_codec`).

Nothing is mixed up silently: a gap, a block that does not follow the stream's previous one or does
not fit the run, or more samples than the run has end the run with an error naming the stream.
"""

from __future__ import annotations

import logging
import math
from typing import Any

import numpy as np
from scipy import fft

from bench.nodes.common import Bus, RunNode, RunRecord, RunRequest
from bench.nodes.graph import GRAPH, Rate, Stream, StreamRates
from bench.nodes.frf_codec import encode_frf
from bench.nodes.lines_codec import encode_lines
from bench.runs.broadband import FRF_OUTPUTS, periodic_frf_estimator
from bench.runs.setup import Excitation, RunKind, run_setup
from bench.runs.stages import EstimatorResult, EstimatorStage
from bench.transport.codec import Block, Gap, decode_block, encode_block
from bench.transport.protocol import RunState
from estimator.line_spectrum import LineSpectrumEstimator
from estimator.welch import CrossSpectrum, WelchParams
from meter.modal import CASING_AXES

log = logging.getLogger(__name__)

PSD_EVERY_AVERAGES = 20
"""Publish the partial PSDs every this many Welch averages [-] (10 s of data with the default 1 s
segments at 50 % overlap: a 60 s run publishes ~6 spectra of 8 x 16 385 values, ~1 MB each)."""

ACCELEROMETERS, SENSORS, DRIVE, PHASE = "platform/accelerometers", "meter/sensors", "meter/drive", "meter/phase"
"""The inputs this node aligns (the graph lists them; their roles are this node's code)."""


class RunFault(Exception):
    """A block that does not fit the run; the message names the stream."""


def _ceil_div(a: int, d: int) -> int:
    return -(-a // d)


def _take_first(parts: list[np.ndarray], n: int) -> tuple[np.ndarray, list[np.ndarray]]:
    """The first ``n`` samples (last axis) of the held blocks ``parts``, contiguous, and what remains.

    Only the blocks that hold those samples are joined: a consumer that lags holds several blocks, and
    joining all of them for every grid range copied each sample once per range it waited through.
    """
    got = k = 0
    while got < n:
        got += parts[k].shape[-1]
        k += 1
    head, rest = parts[:k], parts[k:]
    over = got - n
    if over:
        last = head[-1]
        head[-1], rest = last[..., :last.shape[-1] - over], [last[..., last.shape[-1] - over:], *rest]
    data = head[0] if len(head) == 1 else np.concatenate(head, axis=-1)
    return np.ascontiguousarray(data), rest


class EstimatorRun:
    """Alignment buffers, the estimator stage and the PSD publisher of one run."""

    def __init__(self, psd_pub, req: RunRequest, rates: StreamRates):
        setup = run_setup(req.setup, req.spec)  # the run's own discard (drive start-up) and length
        periodic = lines = None
        if req.spec.excitation is Excitation.PERIODIC:
            # The test plan (period, lines, realisation boundaries) from the run's own config.
            periodic = periodic_frf_estimator(setup.experiments.broadband, setup.fs_hz)
        if req.spec.excitation in (Excitation.MULTISINE, Excitation.CONTROLLED) and setup.table2_grid is not None:
            grid = setup.table2_grid
            lines = LineSpectrumEstimator(setup.fs_hz, grid.period_samples(setup.fs_hz), grid.bins(),
                                          len(CASING_AXES))
        # A controlled run is analysed over its measurement segment only (the controller's schedule, in
        # the spec: a test plan); the periodic FRF's realisations start there.
        start = req.spec.analysis_start
        # Table 2's and the noise floor's whole periods are the batches of the RMS's random error.
        batch = None
        if req.spec.kind in (RunKind.TABLE2, RunKind.NOISE_FLOOR) and setup.table2_grid is not None:
            batch = setup.table2_grid.period_samples(setup.fs_hz)
        self.stage = EstimatorStage(setup.platform, setup.welch, setup.fs_hz, max(setup.discard_samples, start),
                                    periodic, periodic_start=start, lines=lines, batch_samples=batch)
        self.drive_on = req.spec.drive_on
        self.n_total = req.n_total
        self.d = rates.output_decimation
        self.next = 0
        self.block_size = req.setup.block_size
        self.inputs = GRAPH.inputs("estimator", self.drive_on)
        # Full-rate inputs are held from sample ``next`` on, in arrival order, until every one reaches the
        # end of the grid range being filled; ``ends`` is each one's end sample so far.
        self.pending: dict[str, list[np.ndarray]] = {s.path: [] for s in self.inputs if s.rate is Rate.FULL}
        self.ends: dict[str, int] = {path: 0 for path in self.pending}
        self.phase_parts: list[np.ndarray] = []
        self.phase_start = 0  # phase index of the first held output
        self.phase_next = 0  # phase index the next phase block must start at
        self.received = {s.path: {"blocks": 0, "samples": 0, "last": False} for s in self.inputs}
        self.psd_pub = psd_pub
        self.next_psd = PSD_EVERY_AVERAGES
        self.result: EstimatorResult | None = None

    # -------------------------------------------------------------- input
    def receive(self, layout: Stream, block: Block) -> None:
        counts = self.received.get(layout.path)
        if counts is None:
            raise RunFault(f"estimator: a block on {block.key} in a run with the drive off")
        if counts["last"]:
            raise RunFault(f"estimator: {layout.path} sends samples after its end-of-run block")
        last = block.meta.get("last") is True
        if layout.rate is Rate.DECIMATED:
            if block.first_sample != self.phase_next:
                raise RunFault(f"estimator: {layout.path} block starts at output {block.first_sample}, "
                               f"expected {self.phase_next}")
            self.phase_parts.append(block.data[0])
            self.phase_next = block.end_sample
            end, n_end = block.end_sample, _ceil_div(self.n_total, self.d)
        else:
            if block.first_sample != self.ends[layout.path]:
                raise RunFault(f"estimator: {layout.path} block starts at sample {block.first_sample}, "
                               f"expected {self.ends[layout.path]}")
            self.pending[layout.path].append(block.data)
            self.ends[layout.path] = block.end_sample
            end, n_end = block.end_sample, self.n_total
        if end > n_end or last != (end == n_end):
            raise RunFault(f"estimator: {layout.path} block ending at {end} ({'' if last else 'not '}flagged last) "
                           f"does not fit a run of {n_end} samples")
        counts["blocks"] += 1
        counts["samples"] += block.n_samples
        counts["last"] = last

    def _take_phase(self, k0: int, k1: int) -> tuple[np.ndarray, np.ndarray] | None:
        need = k1 - k0
        if self.phase_next - self.phase_start < need:
            return None
        if need == 0:
            return np.empty(0, dtype=np.int64), np.empty(0)
        data, self.phase_parts = _take_first(self.phase_parts, need)
        self.phase_start = k1
        return self.d * (k0 + np.arange(need, dtype=np.int64)), data

    def _take(self, path: str, n: int) -> np.ndarray:
        """The first ``n`` held samples of ``path`` (removed from what is held)."""
        data, self.pending[path] = _take_first(self.pending[path], n)
        return data

    def advance(self, run: RunRecord) -> bool:
        """Process every complete range of the grid; returns whether something was processed."""
        progressed = False
        while self.next < self.n_total:
            a = self.next
            b = min(self.n_total, (a // self.block_size + 1) * self.block_size)
            if any(end < b for end in self.ends.values()):
                break
            phase = None
            if self.drive_on:
                phase = self._take_phase(_ceil_div(a, self.d), _ceil_div(b, self.d))
                if phase is None:
                    break
            n = b - a
            acc, sen = self._take(ACCELEROMETERS, n), self._take(SENSORS, n)
            drv = self._take(DRIVE, n) if DRIVE in self.pending else None
            with run.stage():
                if drv is None:
                    self.stage.process(a, acc, sen[0], sen[1])
                else:
                    self.stage.process(a, acc, sen[0], sen[1], phase[0], phase[1], drv[1])
            self.next = b
            progressed = True
        return progressed

    def publish_psd(self, last: bool = False) -> None:
        welch = self.stage.welch
        self.psd_pub.put(welch.auto_spectra(), meta={"averages": welch.n_averages, **({"last": True} if last else {})})

    def finish(self, run: RunRecord) -> None:
        leftovers = [name for name, held in self.pending.items() if held]
        if leftovers or self.phase_parts:
            raise RunFault(f"estimator: samples beyond the run's end on {', '.join(leftovers) or PHASE}")
        with run.stage():
            self.result = self.stage.result()
        self.publish_psd(last=True)

    def close(self) -> None:
        self.psd_pub.close()


class EstimatorNode(RunNode):
    """The estimator's run protocol; blocks arrive on the four subscribers' threads."""

    name = "estimator"

    def __init__(self, node: Bus, rates: StreamRates):
        super().__init__(node, rates)
        self._objects: EstimatorRun | None = None
        self._last_result: tuple[str, EstimatorResult] | None = None
        self._gaps: dict[str, Gap] = {}
        self.subs = {}
        for lay in GRAPH.inputs(self.name):
            self.subs[lay.path] = node.subscriber(
                lay.node, lay.name, expected_channels=list(lay.channels), expected_fs=rates.of(lay),
                on_block=lambda block, lay=lay: self._on_block(lay, block), on_gap=self._on_gap,
                accept=self.belongs,
                # every input comes in blocks of at most block_size (the loop's accelerometers cut at the
                # controller's unlocks too)
                capacity=node.params.grid_subscriber_capacity)
        node.add_command("result", self._cmd_result)
        node.add_queryable(RESULT_STREAM, lambda payload: self._result_bytes(payload.get("run_id"),
                                                                             payload.get("part")))

    def arm(self, req: RunRequest) -> tuple[RunRecord, dict[str, Any]]:
        if self._objects is not None:
            self._objects.close()
        spectrum_meta = {"axis": "frequency", "df_hz": req.setup.fs_hz / req.setup.welch.nfft}
        self._objects = EstimatorRun(self.publishers(req, {"psd": spectrum_meta})["psd"], req, self.rates)
        run = RunRecord(req, extra={"streams": self._objects.received, "averages": 0})
        return run, {"inputs": [lay.path for lay in self._objects.inputs]}

    def on_abort(self, run: RunRecord) -> None:
        if self._objects is not None:
            self._objects.close()
            self._objects = None

    def _on_gap(self, gap: Gap) -> None:
        # Called just before the block after the gap, on that stream's thread.
        with self.lock:
            self._gaps[gap.key] = gap

    def _on_block(self, layout: Stream, block: Block) -> None:
        with self.lock:
            gap = self._gaps.pop(block.key, None)
            run = self.current(block.meta)
            if run is None:
                return
            objs = self._objects
            try:
                if gap is not None:
                    raise RunFault(f"estimator: {gap}")
                objs.receive(layout, block)
                run.begin()
                if objs.advance(run):
                    run.samples = objs.next
                    run.extra["averages"] = objs.stage.welch.n_averages
                    if run.extra["averages"] >= objs.next_psd:
                        objs.publish_psd()
                        objs.next_psd += PSD_EVERY_AVERAGES
                if objs.next == objs.n_total:
                    objs.finish(run)
                    self._last_result = (run.run_id, objs.result)
                    self.complete(run)
            except RunFault as exc:
                self.fail(run, str(exc))
            except Exception as exc:  # a library error: end the run, keep the node
                log.exception("run %s failed", run.run_id)
                self.fail(run, f"estimator: {type(exc).__name__}: {exc}")
            else:
                if run.state is RunState.RUNNING:
                    self.node.set_state(f"running {run.run_id}")

    def _result(self, run_id: str | None) -> tuple[str, EstimatorResult]:
        got = self._last_result
        if got is None or (run_id is not None and got[0] != run_id):
            run = self.run
            state = "no run" if run is None else f"run {run.run_id} is {run.state}"
            raise ValueError(f"no result for run {run_id!r} ({state})")
        return got

    def _cmd_result(self, payload: dict[str, Any]) -> dict[str, Any]:
        """The scalars of a finished run's result (the matrix: the ``estimator/result`` queryable)."""
        run_id, res = self._result(payload.get("run_id"))
        cs = res.spectrum
        return {"run_id": run_id, "n_averages": cs.n_averages, "channels": list(cs.channels),
                "n_bins": int(cs.f_hz.size), **{k: getattr(res, k) for k in RESULT_SCALARS},
                "matrix": f"get cmfm/{self.node.bench}/{self.name}/{RESULT_STREAM}"}

    def _result_bytes(self, run_id: str | None, part: str | None = None) -> bytes:
        got_id, res = self._result(run_id)
        if part is None or part == "spectrum":
            return encode_result(res, got_id)
        if part == "lines":
            if res.lines is None:
                raise ValueError(f"run {got_id} has no line spectrum (only Table 2's multi-sine runs have)")
            return encode_lines(res.lines, got_id, CASING_AXES)
        if part != "frf":
            raise ValueError(f"unknown result part {part!r} (spectrum, frf, lines)")
        if res.frf is None:
            raise ValueError(f"run {got_id} has no periodic FRF (only the broadband run has)")
        return encode_frf(res.frf, got_id, CASING_AXES, FRF_OUTPUTS)


# ----------------------------------------------------------------------------------- result on the wire
RESULT_STREAM = "result"
"""``cmfm/<bench>/estimator/result``: a queryable (not a publication) replying with the result block."""
RESULT_SCALARS = ("delta_phi_mean_rad", "delta_phi_rms_rad", "n_delta_phi", "drive_frequency_hz",
                  "drive_amplitude_m", "delta_phi_rms_u")


def result_channels(channels: tuple[str, ...]) -> tuple[list[str], list[int], list[int]]:
    """Channel names of the result block (``re:<i>:<j>``, ``im:<i>:<j>`` for the upper triangle i <= j of
    the Hermitian matrix) and the row/column index of each pair."""
    rows, cols = np.triu_indices(len(channels))
    names = [f"{part}:{channels[i]}:{channels[j]}" for i, j in zip(rows, cols, strict=True) for part in ("re", "im")]
    return names, rows.tolist(), cols.tolist()


def encode_result(res: EstimatorResult, run_id: str) -> bytes:
    """An :class:`EstimatorResult` as one block (:mod:`bench.transport.codec`): the upper triangle of the
    cross-spectral matrix as real/imaginary rows over frequency (column ``b`` at ``b * df_hz``; "fs_hz" =
    bins per Hz), the scalars in the header (NaN as null)."""
    cs = res.spectrum
    names, rows, cols = result_channels(cs.channels)
    upper = cs.g[rows, cols]  # (n_pairs, nf) complex
    data = np.empty((2 * len(rows), cs.g.shape[2]))
    data[0::2], data[1::2] = upper.real, upper.imag
    scalars = {k: getattr(res, k) for k in RESULT_SCALARS}
    meta = {"run_id": run_id, "axis": "frequency", "df_hz": cs.fs_hz / cs.params.nfft,
            "n_averages": cs.n_averages, "matrix_channels": list(cs.channels), "spectrum_fs_hz": cs.fs_hz,
            **{k: (None if isinstance(v, float) and not math.isfinite(v) else v) for k, v in scalars.items()}}
    units = ["unit_i unit_j/Hz"] * len(names)
    return encode_block(data, seq=0, first_sample=0, fs_hz=cs.params.nfft / cs.fs_hz,
                        channels=names, units=units, meta=meta)


def decode_result(payload: bytes, welch: WelchParams) -> tuple[str, EstimatorResult]:
    """Inverse of :func:`encode_result`: ``(run_id, result)``; ``welch`` are the run's Welch settings. The
    lower triangle is the conjugate of the upper, as :class:`~estimator.welch.WelchEstimator` builds it."""
    block = decode_block(payload)
    m = block.meta
    channels = tuple(m["matrix_channels"])
    names, rows, cols = result_channels(channels)
    if list(block.channels) != names:
        raise ValueError(f"result block channels {block.channels[:4]}... do not match matrix channels {channels}")
    n, nf = len(channels), block.n_samples
    upper = block.data[0::2] + 1j * block.data[1::2]
    g = np.empty((n, n, nf), dtype=complex)
    g[rows, cols] = upper
    g[cols, rows] = np.conj(upper)
    fs = float(m["spectrum_fs_hz"])
    cs = CrossSpectrum(f_hz=fft.rfftfreq(welch.nfft, d=1.0 / fs), g=g, n_averages=int(m["n_averages"]),
                       channels=channels, fs_hz=fs, params=welch)
    if cs.f_hz.size != nf:
        raise ValueError(f"result block has {nf} bins, the Welch settings give {cs.f_hz.size}")

    def num(k: str) -> float:
        return float("nan") if m[k] is None else float(m[k])

    return str(m["run_id"]), EstimatorResult(
        spectrum=cs, delta_phi_mean_rad=num("delta_phi_mean_rad"), delta_phi_rms_rad=num("delta_phi_rms_rad"),
        n_delta_phi=int(m["n_delta_phi"]), drive_frequency_hz=num("drive_frequency_hz"),
        drive_amplitude_m=num("drive_amplitude_m"), delta_phi_rms_u=num("delta_phi_rms_u"))


def serve(bench: str, connect: list[str] | None, listen: list[str] | None, zenoh_config: str | None,
          config: str | None) -> int:
    """Run the estimator node until SIGINT/SIGTERM, ``cmd/shutdown`` or the launcher's exit."""
    from bench.nodes.runner import open_node

    with open_node("estimator", bench, connect, listen, zenoh_config, config) as (node, rates):
        e = EstimatorNode(node, rates)
        e.ready()
        node.wait()
    return 0
