"""The bench's dataflow graph: every node, every stream, who produces and who consumes it.

This is the one description of the bench's data. Everything else is derived from it:

* the nodes declare their publishers and subscribers from it (:mod:`bench.nodes.platform_node`, ...);
* the executor's completeness check asks it which streams a run needs complete, and how many samples;
* the in-process run and the node processes run the same node code; only the bus differs
  (:mod:`bench.nodes.memory_bus`);
* the Rerun bridge logs each stream on the entities named here;
* the node commands' help and the stream table of ``docs/topics.md`` are generated from it
  (``python -m bench.nodes.topics_doc docs/topics.md``; a test fails when they differ).

Adding a stream: one :class:`Stream` entry in :data:`GRAPH`, plus the code that produces it (the
producer's step returns an array under the stream's name). The start order (consumers armed before
their producers) follows from the edges.

Units are SI; ``fs`` is ``[experiments] fs_hz``, ``d`` is ``[meter.demodulator] output_decimation``,
``D`` is ``[transport] monitor_decimation`` (every stream's monitor-rate copy, :func:`monitor_decimation`).
"""

from __future__ import annotations

import enum
import math
from collections.abc import Iterable
from dataclasses import dataclass, field

from bench.recording import blueprint as bp
from bench.runs.stages import ESTIMATOR_CHANNELS
from meter.modal import CASING_AXES


class Rate(enum.Enum):
    """How a stream's sample axis relates to the run's sample clock."""

    FULL = "fs"
    """One sample per input sample (``fs``)."""
    DECIMATED = "fs / d"
    """One sample every ``d`` input samples; sample k is at input sample k d."""
    SPECTRUM = "frequency"
    """The sample axis is frequency (column b at b ``df_hz``); ``fs`` in the header is bins per Hz."""


class When(enum.Enum):
    """In which runs a stream is published."""

    ALWAYS = "every run"
    DRIVE_ON = "drive-on runs only"

    def applies(self, drive_on: bool) -> bool:
        return self is When.ALWAYS or drive_on


@dataclass(frozen=True)
class StreamRates:
    """The fixed sample rates of a bench's streams: ``fs`` [Hz] and the Delta-phi decimation ``d`` [-]."""

    fs_hz: float
    output_decimation: int

    def __post_init__(self) -> None:
        if not (math.isfinite(self.fs_hz) and self.fs_hz > 0):
            raise ValueError(f"experiments.fs_hz must be positive, got {self.fs_hz}")
        d = self.output_decimation
        if isinstance(d, bool) or not isinstance(d, int) or d < 1:
            raise ValueError(f"meter.demodulator.output_decimation must be an integer >= 1, got {d!r}")

    def of(self, stream: Stream) -> float | None:
        """Sample rate of ``stream`` [Hz]; None for a spectrum (its rate depends on the Welch settings)."""
        if stream.rate is Rate.FULL:
            return self.fs_hz
        if stream.rate is Rate.DECIMATED:
            return self.fs_hz / self.output_decimation
        return None

    def samples(self, stream: Stream, n_total: int) -> int:
        """Samples a complete run of ``n_total`` input samples has on ``stream`` [-]."""
        if stream.rate is Rate.DECIMATED:
            return -(-n_total // self.output_decimation)
        return n_total


@dataclass(frozen=True)
class Stream:
    """One published stream ``cmfm/<bench>/<node>/<name>``.

    Attributes
    ----------
    node, name : str
        Producer node and stream name.
    channels, units : tuple of str
        Channel names (the rows of every block) and their SI units.
    rate : Rate
        Sample axis of the stream.
    when : When
        In which runs it is published.
    consumers : tuple of str
        Nodes that subscribe to it (outside tools may subscribe to anything).
    complete : bool
        Whether a run needs it complete: every sample published by the producer and, for each consumer,
        received (the executor checks the counters of both).
    rerun : tuple of (entity, first row, end row)
        Rerun entities the stream's rows are shown on (:mod:`bench.recording.blueprint`).
    feedback : tuple of str
        Consumers (of ``consumers``) whose edge closes a feedback loop: the controller observing the
        accelerometers its drive produced. The start order ignores these edges, so the loop's own
        source (the controller) is armed last and starts the run.
    block : str
        What one block holds (for the docs).
    doc : str
        What the stream carries.
    """

    node: str
    name: str
    channels: tuple[str, ...]
    units: tuple[str, ...]
    rate: Rate
    doc: str
    when: When = When.ALWAYS
    consumers: tuple[str, ...] = ()
    complete: bool = True
    rerun: tuple[tuple[str, int, int], ...] = ()
    block: str = "block_size"
    feedback: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        if len(self.channels) != len(self.units):
            raise ValueError(f"stream {self.path}: {len(self.channels)} channels but {len(self.units)} units")
        stray = [c for c in self.feedback if c not in self.consumers]
        if stray:
            raise ValueError(f"stream {self.path}: feedback edge to {stray[0]!r}, which is not a consumer")

    def forward_consumers(self) -> tuple[str, ...]:
        """The consumers over forward (not feedback) edges."""
        return tuple(c for c in self.consumers if c not in self.feedback)

    @property
    def path(self) -> str:
        """``<node>/<name>``, as used in messages and status."""
        return f"{self.node}/{self.name}"


@dataclass(frozen=True)
class NodeSpec:
    """One node process of the bench."""

    name: str
    doc: str


@dataclass(frozen=True)
class Graph:
    """Nodes and streams; the edges are each stream's producer -> consumers."""

    nodes: tuple[NodeSpec, ...]
    streams: tuple[Stream, ...]
    _by_path: dict[str, Stream] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        names = [n.name for n in self.nodes]
        by_path: dict[str, Stream] = {}
        for s in self.streams:
            if s.path in by_path:
                raise ValueError(f"stream {s.path} is declared twice")
            for n in (s.node, *s.consumers):
                if n not in names:
                    raise ValueError(f"stream {s.path} names unknown node {n!r}")
            by_path[s.path] = s
        object.__setattr__(self, "_by_path", by_path)

    @property
    def node_names(self) -> tuple[str, ...]:
        return tuple(n.name for n in self.nodes)

    def node(self, name: str) -> NodeSpec:
        for n in self.nodes:
            if n.name == name:
                return n
        raise KeyError(f"no node {name!r} in the graph (known: {', '.join(self.node_names)})")

    def stream(self, path: str) -> Stream:
        """The stream ``<node>/<name>``."""
        try:
            return self._by_path[path]
        except KeyError:
            raise KeyError(f"no stream {path!r} in the graph (known: {', '.join(self._by_path)})") from None

    def outputs(self, node: str, drive_on: bool | None = None) -> tuple[Stream, ...]:
        """Streams ``node`` publishes (in a run with ``drive_on``, or all when None)."""
        return tuple(s for s in self.streams
                     if s.node == node and (drive_on is None or s.when.applies(drive_on)))

    def inputs(self, node: str, drive_on: bool | None = None) -> tuple[Stream, ...]:
        """Streams ``node`` subscribes to (in a run with ``drive_on``, or all when None)."""
        return tuple(s for s in self.streams
                     if node in s.consumers and (drive_on is None or s.when.applies(drive_on)))

    def start_order(self) -> tuple[str, ...]:
        """Nodes in the order a run is started: every consumer before its producers (sources last).

        Feedback edges (:attr:`Stream.feedback`) do not count: the node a loop starts from (the
        controller, whose lead frames begin the run) is armed after the nodes it feeds."""
        order: list[str] = []
        remaining = list(self.node_names)
        while remaining:
            # A node is ready when every node consuming its outputs (forward edges) is already armed.
            ready = [n for n in remaining
                     if all(c in order for s in self.outputs(n) for c in s.forward_consumers() if c != n)]
            if not ready:
                raise ValueError(f"the dataflow graph has a cycle among {', '.join(remaining)}")
            order.append(ready[0])
            remaining.remove(ready[0])
        return tuple(order)

    @property
    def source(self) -> str:
        """The node that starts a run (armed last)."""
        return self.start_order()[-1]

    def required(self, drive_on: bool) -> tuple[Stream, ...]:
        """Streams a run with ``drive_on`` needs complete."""
        return tuple(s for s in self.streams if s.complete and s.when.applies(drive_on))


CASING_UNITS: tuple[str, ...] = ("m/s^2", "m/s^2", "m/s^2", "rad/s^2", "rad/s^2", "rad/s^2")
LEG_CHANNELS: tuple[str, ...] = tuple(f"leg{k}" for k in range(1, 7))
COIL_CHANNELS: tuple[str, ...] = tuple(f"coil{k}" for k in range(1, 7))

GRAPH = Graph(
    nodes=(
        NodeSpec("controller", "leg accelerometers -> the shaker controller's coil current drive (starts each run "
                               "with its lead frames; open loop: a force program through its static output "
                               "transformation)"),
        NodeSpec("platform", "coil current drive -> Stewart platform -> casing motion and leg accelerometers"),
        NodeSpec("meter", "casing motion -> the as-built meter: sensors, casing accelerometers, drive, Delta-phi"),
        NodeSpec("estimator", "accelerometers + meter streams -> Welch cross-spectra, Delta-phi statistics"),
    ),
    streams=(
        Stream("controller", "drive", COIL_CHANNELS, ("A",) * 6, Rate.FULL,
               "the six voice-coil current commands i_cmd, the platform's only input; the controller streams "
               "them ahead of the accelerometer samples it has observed",
               consumers=("platform",), rerun=((bp.COIL_DRIVE, 0, 6),),
               block="at most block_size, cut on the block_size grid and, in a closed-loop run, at each sample "
                     "up to which the controller must observe before it computes its next drive"),
        Stream("platform", "casing", CASING_AXES, CASING_UNITS, Rate.FULL,
               "casing motion a0 at the meter origin, physical: the meter's input",
               consumers=("meter",), rerun=((bp.CASING_LINEAR, 0, 3), (bp.CASING_ANGULAR, 3, 6))),
        Stream("platform", "accelerometers", LEG_CHANNELS, ("m/s^2",) * 6, Rate.FULL,
               "the six leg accelerometers (leg-axial) as the DAQ reads them: noise, 24-bit quantisation, "
               "clipping; the controller observes them (a feedback edge)", consumers=("estimator", "controller"),
               feedback=("controller",), rerun=((bp.LEG_ACCELEROMETERS, 0, 6),), block="those of controller/drive"),
        Stream("meter", "sensors", ("s1", "s2"), ("m", "m"), Rate.FULL,
               "pick-off sensor signals as measured (as-built gains, crosstalk, noise)",
               consumers=("estimator",), rerun=((bp.SENSORS, 0, 2),)),
        Stream("meter", "casing_accelerometers", CASING_AXES, CASING_UNITS, Rate.FULL,
               "a0 as the casing's own accelerometers measure it: physical a0 + white noise at "
               "`[platform.accelerometer] noise_asd_m_s2_rthz`, seeded from its `seed` and the run's seed",
               rerun=((bp.CASING_MEASURED_LINEAR, 0, 3), (bp.CASING_MEASURED_ANGULAR, 3, 6))),
        Stream("meter", "drive", ("drive_moment", "drive_frequency"), ("N m", "Hz"), Rate.FULL,
               "drive moment M_act and PLL frequency", when=When.DRIVE_ON, consumers=("estimator",),
               rerun=((bp.DRIVE, 0, 2),)),
        Stream("meter", "phase", ("delta_phi", "flow"), ("rad", "kg/s"), Rate.DECIMATED,
               "Delta-phi (Eq. 24) and the flow Delta-phi / S; sample k is at input sample k d",
               when=When.DRIVE_ON, consumers=("estimator",), rerun=((bp.PHASE, 0, 1), (bp.FLOW, 1, 2)),
               block="the outputs of one input block"),
        Stream("estimator", "psd", tuple(f"psd_{c}" for c in ESTIMATOR_CHANNELS),
               ("(m/s^2)^2/Hz",) * 3 + ("(rad/s^2)^2/Hz",) * 3 + ("m^2/Hz",) * 2, Rate.SPECTRUM,
               "partial Welch PSDs every 20 averages and at the end; column b is at b `df_hz` (header), "
               "`averages` in the header; `first_sample` counts columns over the stream",
               complete=False, rerun=((bp.PSD_CASING, 0, 6), (bp.PSD_ACT_COR, 6, 8)), block="nfft / 2 + 1"),
    ),
)
"""The bench's dataflow graph."""


def monitor_decimation(stream: Stream, decimation: int) -> int:
    """Decimation of ``stream``'s monitor-rate copy ``cmfm/<bench>/<node>/monitor/<name>`` for observers
    (``[transport] monitor_decimation``); a spectrum is copied whole."""
    return 1 if stream.rate is Rate.SPECTRUM else decimation


def _units(units: Iterable[str]) -> str:
    out: list[str] = []
    for u in units:
        if out and out[-1][0] == u:
            out[-1] = (u, out[-1][1] + 1)
        else:
            out.append((u, 1))
    return ", ".join(f"`{u}`" + (f" x{n}" if n > 1 else "") for u, n in out)


def _channels(channels: tuple[str, ...]) -> str:
    if len(channels) > 6:
        return f"`{channels[0]} ... {channels[-1]}`"
    return "`" + " ".join(channels) + "`"


def stream_table(graph: Graph = GRAPH) -> str:
    """The Markdown stream table of ``docs/topics.md``."""
    lines = ["| key | channels (order) | units | fs [Hz] | block [samples] | published | consumed by | "
             "needed complete | monitor copy (observers) | notes |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    fs = {Rate.FULL: "fs", Rate.DECIMATED: "fs / d", Rate.SPECTRUM: "nfft / fs (bins per Hz)"}
    mon = {Rate.FULL: "fs / D", Rate.DECIMATED: "fs / (d D)", Rate.SPECTRUM: "every block"}
    for s in graph.streams:
        lines.append(f"| `cmfm/<bench>/{s.path}` | {_channels(s.channels)} | {_units(s.units)} | {fs[s.rate]} | "
                     f"{s.block} | {s.when.value} | {', '.join(s.consumers) or '(observers only)'} | "
                     f"{'yes' if s.complete else 'no'} | `cmfm/<bench>/{s.node}/monitor/{s.name}` at "
                     f"{mon[s.rate]} | {s.doc} |")
    return "\n".join(lines)


def node_table(graph: Graph = GRAPH) -> str:
    """The Markdown table of nodes with the keys each publishes and consumes."""
    lines = ["| node | publishes | consumes | role |", "|---|---|---|---|"]
    for n in graph.nodes:
        pubs = ", ".join(f"`{s.path}`" for s in graph.outputs(n.name)) or "-"
        subs = ", ".join(f"`{s.path}`" for s in graph.inputs(n.name)) or "-"
        lines.append(f"| `{n.name}` | {pubs} | {subs} | {n.doc} |")
    return "\n".join(lines)


def node_help(name: str, graph: Graph = GRAPH) -> str:
    """One paragraph for a node command's help: its role, what it consumes and publishes."""
    n = graph.node(name)
    subs = ", ".join(s.path for s in graph.inputs(name)) or "nothing (it is the source)"
    pubs = ", ".join(s.path for s in graph.outputs(name))
    return f"Run the {name} node: {n.doc}. Consumes {subs}; publishes {pubs}."


BEGIN, END = "<!-- graph:begin (generated by python -m bench.nodes.topics_doc; do not edit) -->", "<!-- graph:end -->"


def render_section(graph: Graph = GRAPH) -> str:
    """The generated part of ``docs/topics.md``: nodes, then streams."""
    return "\n".join([BEGIN, "", node_table(graph), "", stream_table(graph), "", END])
