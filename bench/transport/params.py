"""Parameters of the bench's transport (``[transport]``), in a module of its own that imports no zenoh.

Every timeout and poll interval of the transport, the node executor and the nodes lives here, so one
config section tunes them all. The transport modules take a :class:`TransportParams` as an argument; they
never read the config themselves (the caller builds the parameters, e.g. with ``bench.config.build``).
"""

from __future__ import annotations

import dataclasses
import json
import math
from dataclasses import dataclass

from paramdoc import documented, param

#: Fields that are times in seconds: each must be a finite number > 0.
_SECONDS = (
    "query_timeout_s", "ready_timeout_s", "stop_grace_s", "down_timeout_s", "shutdown_timeout_s",
    "launcher_poll_s", "parent_poll_s", "shutdown_delay_s", "gone_poll_s", "shutdown_resend_s", "thread_join_timeout_s",
    "match_poll_s", "log_interval_s", "queue_put_poll_s", "subscriber_close_timeout_s", "run_poll_s",
    "run_status_every_s", "run_status_max_every_s", "run_status_timeout_s", "call_poll_s", "start_run_timeout_s", "result_timeout_s",
    "abort_timeout_s", "stall_timeout_s", "idle_poll_s", "max_run_s", "heartbeat_s", "hung_after_s",
    "silent_after_s", "link_settle_s", "recover_s", "drive_wait_s", "monitor_interval_s", "data_shm_wait_poll_s",
)
#: Fields that are integers >= 1.
_COUNTS = ("rendezvous_base_port", "rendezvous_port_span", "connect_timeout_ms", "lease_ms", "keep_alive",
           "block_wait_before_close_us", "subscriber_capacity", "grid_subscriber_capacity", "open_attempt_ms", "max_block_bytes", "max_channels",
           "observer_capacity", "monitor_decimation", "monitor_block_samples", "drive_lead_blocks", "data_shm_pool_mib",
           "node_malloc_arenas", "node_malloc_threshold_mib")


@documented
@dataclass(frozen=True)
class TransportParams:
    """How the bench's node processes (platform, meter, estimator) talk over Eclipse Zenoh.

    Keys: cmfm/<bench>/<node>/<stream> (docs/topics.md). Times in s unless the key says ms or us.
    Topology: a star. The launcher starts a small router process (a Python session in zenoh mode
    "router"; no router binary is packaged) listening on the rendezvous endpoint, and every node is a
    zenoh client of it. Only the router listens on a socket.
    """

    rendezvous: str = param(
        "", "",
        'Endpoint of the rendezvous router, e.g. "tcp/127.0.0.1:17447". "" = derived from the bench name: '
        "tcp/127.0.0.1:<rendezvous_base_port + crc32(bench) % rendezvous_port_span>, so benches with "
        "different names on one machine get different routers (their keys differ anyway).",
    )
    rendezvous_base_port: int = param(
        17447, "-", "First port of the derived range (below Linux's ephemeral range)."
    )
    rendezvous_port_span: int = param(1000, "-", "Number of ports in the derived range.")
    node_mode: str = param(
        "client", "",
        'Zenoh mode of the nodes: "client" (of the router) or "peer". Observed with zenoh 1.10 in peer '
        "mode: after a direct peer link was closed (a consumer stalled past the lease), the two peers "
        "sometimes never reconnected and the router did not relay between them; clients reconnect to the "
        "router and their data flows again within ~0.2 s.",
    )
    connect_timeout_ms: int = param(
        10000, "ms", "How long a client waits for the router when it opens its session (nodes may start first)."
    )
    listen: tuple[str, ...] = param(
        ("tcp/127.0.0.1:0",), "",
        "Listen endpoints of a node in peer mode (unused by clients): loopback only, zenoh's own default is "
        "every interface. With three or more peers every one needs a listener, or they do not relay.",
    )
    lease_ms: int = param(
        10000, "ms",
        "Link lease: zenoh closes a link that stays silent this long. Observed with 1000 ms on a loaded "
        "2-core host: links dropped with no fault (blocks lost, runs failed). Hung nodes are not found by "
        "the lease but by the executor's heartbeat watchdog (hung_after_s, silent_after_s), so the lease "
        "only has to survive load: zenoh's default.",
    )
    keep_alive: int = param(4, "-", "Keep-alive messages per lease period (zenoh's default).")
    block_wait_before_close_us: int = param(
        5000000, "us", "With congestion control BLOCK, a put blocked this long makes zenoh close the link (zenoh: 5 s)."
    )
    shared_memory: bool = param(
        False, "",
        "Zenoh's shared-memory transport between processes of one host (zenoh's default: on; then any "
        "message > 3 kB travels through a 16 MB pool). Off: observed with it on (300 blocks of 32 kB to a "
        "consumer that paused 0.4 s), the producer was not slowed down, and when it exited right after its "
        "last put only 27-53 of the 300 blocks arrived, without any gap to show it. Off: all 300, every run.",
    )
    data_shared_memory: bool = param(
        True, "",
        "The node-to-node streams on the bench's private data router (loopback, one host, started by the "
        "launcher) go through zenoh shared memory: a producer copies each encoded block once into its pool "
        "(data_shm_pool_mib), the data router and the consumers pass a reference, and each consumer copies "
        "it out once. Measured on a 2-core host with 144 kB blocks: 30 us CPU to put, 28 us to take, 24 us "
        "in the router, against 98, 109 and 160 us over TCP. A block that finds the pool full (its "
        "consumers are behind) goes as ordinary bytes, so back-pressure stays zenoh's BLOCK congestion "
        "control; zenoh's implicit optimisation (every large message into a hidden pool, see "
        "shared_memory) stays off. The public router's sessions (observers, other machines) never use it.",
    )
    data_shm_pool_mib: int = param(
        8, "MiB",
        "Each producing node's shared-memory pool for its data-path blocks: the blocks in flight to its "
        "consumers (a block of 6 channels x 24 000 samples is 1.15 MB). Its pages count in the memory of the "
        "producer, the data router and each consumer: in a table2_5 run the estimator peaked at 367 MiB with "
        "8 MiB pools, 392 MiB with 16 and 438 MiB with 32.",
    )
    data_shm_wait_s: float = param(
        0.5, "s",
        "A data-path block that finds its node's pool full waits this long for the consumers to release "
        "buffers (the slowest consumer's back-pressure) before it goes as bytes through TCP, which cost the "
        "producer, the router and each consumer several times the CPU: with 1 s blocks and no wait a third of "
        "the platform's and the meter's blocks went as bytes in `bench_nodes.py --duration 10`.",
    )
    data_shm_wait_poll_s: float = param(
        0.001, "s", "How often a block waiting for room in the pool looks again (garbage-collecting released "
                    "buffers).")
    node_malloc_arenas: int = param(
        2, "-",
        "glibc malloc arenas of each process the launcher starts (it sets MALLOC_ARENA_MAX unless the "
        "environment already does). A node computes on its subscriber threads (the estimator on four), and "
        "with glibc's default of 8 arenas per core each thread's arena kept the large blocks it had freed: "
        "the estimator peaked at 498 MiB in a table2_5 run, against 387 MiB with 2 arenas (same speed).",
    )
    node_malloc_threshold_mib: int = param(
        32, "MiB",
        "glibc malloc's mmap and trim thresholds of each process the launcher starts (MALLOC_MMAP_THRESHOLD_ "
        "and MALLOC_TRIM_THRESHOLD_, unless the environment sets them). A node's subscriber threads "
        "allocate from non-main arenas, which glibc trims back to the kernel after every large free; each "
        "block then faulted its temporaries in again: the meter took 1.35 million page faults (4.9 s "
        "system time) in a `bench_nodes.py --duration 10` campaign, 16 000 with 32 MiB (the controller's "
        "drive-period arrays, 22 MB, stay below it). Peak memory in a table2_5 run: controller 380, "
        "estimator 359 MiB (355 and 346 with 4 MiB, where the controller faulted 770 000 times).",
    )
    subscriber_capacity: int = param(64, "-", "Blocks buffered between zenoh and a subscriber's drain thread.")
    grid_subscriber_capacity: int = param(
        8, "-",
        "The same for the streams in blocks of at most block_size (the meter's input and outputs, the "
        "estimator's inputs): 8 s a consumer may lag behind at 1 s blocks. With 64, the estimator held a minute of accelerometer samples while the "
        "meter caught up, and its peak memory grew with the run's length.",
    )
    max_block_bytes: int = param(
        16 * 2**20, "bytes",
        "Largest message a session takes (zenoh's transport/link/rx/max_message_size, on every node, tool "
        "and the router) and largest block a subscriber accepts (else rejected as too_large). The "
        "estimator's result block is ~9.4 MB at the defaults (36 channel pairs x 2 x 16 385 bins x 8 bytes); "
        "a data block of 12 channels x 24 000 samples is 2.3 MB.",
    )
    max_channels: int = param(64, "-", "Most channels a block may have (else rejected as channel_count).")
    heartbeat_s: float = param(
        0.1, "s", "Interval of a node's heartbeat on cmfm/<bench>/<node>/heartbeat, put by a thread of its own."
    )
    hung_after_s: float = param(
        1.0, "s",
        "Executor watchdog: a stopped process (SIGSTOP, T in /proc) whose heartbeat has not arrived for this "
        "long is hung; with the watch's poll and a run_status round it is reported within ~1.6 s.",
    )
    silent_after_s: float = param(
        5.0, "s",
        "Executor watchdog: a node whose process runs (or is on another machine) is hung after this long "
        "without a heartbeat. Longer: observed beside two CPU hogs, a busy meter's heartbeat thread once "
        "waited 1.1 s for the GIL while the node was well.",
    )
    link_settle_s: float = param(
        0.2, "s",
        "A liveliness token that went while its process still runs is judged this long after: time for the "
        "process exit (killed) or the other tokens (router lost) to show, so the cause named is the right one.",
    )
    recover_s: float = param(
        3.0, "s", "Before a run: how long a hung or invisible node may take to come back before it is restarted."
    )
    observer_capacity: int = param(
        256, "-", "Blocks buffered per stream for an observer of the executor (e.g. the Rerun bridge)."
    )
    monitor_decimation: int = param(
        48, "-",
        "Every stream's monitor-rate copy for observers (cmfm/<bench>/<node>/monitor/<stream>) keeps the samples "
        "whose absolute index is a multiple of this (as the Rerun view does, [rerun] display_decimation: 24 kHz "
        "/ 48 = 500 Hz); spectra are copied whole.",
    )
    monitor_block_samples: int = param(
        500, "-",
        "Samples per block of a monitor-rate copy (500 = 1 s at 500 Hz): an observer's cost is per block, so "
        "the copy gathers the kept samples of several data blocks (a block flagged last is sent at once).",
    )
    monitor_interval_s: float = param(
        0.2, "s",
        "A monitor-rate copy sends a block at most this often (wall clock) while it holds fewer than 20 x "
        "monitor_block_samples: a bench running 25x faster than real time would otherwise send 25 blocks per "
        "second per stream, and every observer pays per block (the decoding, its statistics); in real time it "
        "changes nothing.",
    )
    max_run_s: float = param(
        86400.0, "s", "Longest run a node accepts in start_run (a day: longer site replays go in several runs)."
    )
    query_timeout_s: float = param(
        2.0, "s", "Timeout of status/command queries (bench.transport.node.call, get_status, all_status, ...)."
    )
    ready_timeout_s: float = param(15.0, "s", "Launcher: longest wait for a node's liveliness token.")
    stop_grace_s: float = param(
        3.0, "s", "Launcher: wait after SIGINT, then after SIGTERM, before SIGKILL."
    )
    zenoh_log: str = param("error", "", "Zenoh's log level unless RUST_LOG is set.")
    # --- polls and timeouts of the launcher (bench.transport.launcher) ---
    launcher_poll_s: float = param(0.05, "s", "Launcher: poll interval of process exits while waiting.")
    open_attempt_ms: int = param(
        250, "ms",
        "Launcher: one attempt to reach the router; between attempts it checks the router process.",
    )
    down_timeout_s: float = param(
        10.0, "s", "bench down: longest wait for every node of the bench to go (bench.transport.launcher.down)."
    )
    # --- nodes and client calls (bench.transport.node) ---
    parent_poll_s: float = param(
        0.5, "s", "Node: interval of the check that the launcher process still exists."
    )
    shutdown_delay_s: float = param(
        0.05, "s", "Node: delay between the reply to cmd/shutdown and the stop request, so the reply leaves first."
    )
    gone_poll_s: float = param(0.1, "s", "Poll interval while waiting for liveliness tokens to disappear.")
    shutdown_resend_s: float = param(
        1.0, "s", "Interval between repeated shutdown commands to a node that is still alive."
    )
    shutdown_timeout_s: float = param(
        5.0, "s", "shutdown_bench: longest wait for the nodes of a bench to go."
    )
    thread_join_timeout_s: float = param(
        2.0, "s", "Closing a liveliness watcher or a queryable waits this long for its thread."
    )
    # --- streams (bench.transport.streams) ---
    match_poll_s: float = param(
        0.01, "s", "Poll interval while waiting for a subscriber to match a publisher (or blocks to arrive)."
    )
    log_interval_s: float = param(
        1.0, "s", "At most one log line per key and kind of stream trouble per this interval; the rest is counted."
    )
    queue_put_poll_s: float = param(
        0.1, "s",
        "A subscriber's drain thread retries a put into its full queue this often (back-pressure that stays "
        "stoppable).",
    )
    subscriber_close_timeout_s: float = param(
        2.0, "s", "Closing a subscriber waits this long for its drain thread."
    )
    # --- the node executor's run protocol (bench.lab.node_executor) ---
    run_poll_s: float = param(
        0.05, "s",
        "Executor: liveliness check interval during a run (a lost node is reported within this plus the "
        "abort calls).",
    )
    run_status_every_s: float = param(
        0.05, "s",
        "Executor: the shortest cmd/run_status interval during a run (near its end, and before the estimator "
        "reports progress): the run's end is seen within this.",
    )
    run_status_max_every_s: float = param(
        0.5, "s",
        "Executor: the longest cmd/run_status interval. Mid-run the next query comes after half the time left at "
        "the estimator's rate so far, within [run_status_every_s, this]: fewer queries for the nodes to serve, "
        "and progress (and a stall) is seen this fresh. Liveliness is watched every run_poll_s regardless.",
    )
    run_status_timeout_s: float = param(
        0.5, "s", "Executor: timeout of one run_status query (short: liveliness is the main watch)."
    )
    call_poll_s: float = param(
        0.01, "s", "Executor: poll interval for a command's reply while watching liveliness."
    )
    start_run_timeout_s: float = param(
        30.0, "s", "Executor: timeout of cmd/start_run (the node builds the run's models while the query waits)."
    )
    result_timeout_s: float = param(
        30.0, "s",
        "Executor: timeout of the estimator/result query (the matrix's upper triangle, ~9 MB at the defaults).",
    )
    abort_timeout_s: float = param(0.5, "s", "Executor: timeout of each cmd/abort_run after a failure.")
    stall_timeout_s: float = param(
        30.0, "s", "Executor: a run whose estimator makes no progress for this long is declared stalled."
    )
    # --- the nodes (bench.nodes) ---
    idle_poll_s: float = param(
        0.1, "s", "Platform and controller nodes: how often their main loops look for a stop or abort request "
        "while they wait.",
    )
    drive_lead_blocks: int = param(
        2, "-",
        "Controller node: block_size blocks of drive it streams ahead of the accelerometer samples it has "
        "observed, wherever the program's drive is already determined (its output buffer; an open-loop "
        "program's first ones are the run's lead frames; a closed-loop program's drive within its frozen "
        "periods, and at least [controller] lead_s ahead), so that the platform computes one block while the "
        "controller observes another. In blocks of the closed loop's 0.25 s lead instead, the loop carried 5x "
        "the messages (14 815 against 3 053 in `bench_nodes.py --duration 10`), each about 1 ms of CPU "
        "through the nodes.",
    )
    drive_wait_s: float = param(
        30.0, "s",
        "Platform node: a run whose drive stops arriving for this long fails, naming the stream "
        "(the controller's; the executor's stall_timeout_s watches the whole chain).",
    )

    def __post_init__(self) -> None:
        if isinstance(self.listen, list):  # from JSON or a config table
            object.__setattr__(self, "listen", tuple(self.listen))
        if self.rendezvous and "/" not in self.rendezvous:
            raise ValueError(f"rendezvous must be a zenoh endpoint like 'tcp/host:port', got {self.rendezvous!r}")
        if self.node_mode not in ("client", "peer"):
            raise ValueError(f"node_mode must be 'client' or 'peer', got {self.node_mode!r}")
        for name in _COUNTS:
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise ValueError(f"{name} must be an integer >= 1, got {value!r}")
        if self.rendezvous_base_port + self.rendezvous_port_span - 1 > 65535:
            raise ValueError(f"rendezvous ports {self.rendezvous_base_port}+{self.rendezvous_port_span} exceed 65535")
        for name in ("shared_memory", "data_shared_memory"):
            if not isinstance(getattr(self, name), bool):
                raise ValueError(f"{name} must be true or false, got {getattr(self, name)!r}")
        if not isinstance(self.listen, tuple) or not all(isinstance(e, str) and "/" in e for e in self.listen):
            raise ValueError(f"listen must be a list of zenoh endpoints, got {self.listen!r}")
        for name in _SECONDS:
            value = getattr(self, name)
            if isinstance(value, bool) or not (isinstance(value, int | float) and math.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be > 0 s, got {value!r}")
        if self.run_status_every_s > self.run_status_max_every_s:
            raise ValueError(f"run_status_every_s ({self.run_status_every_s} s) must not exceed run_status_max_every_s "
                             f"({self.run_status_max_every_s} s)")
        w = self.data_shm_wait_s
        if isinstance(w, bool) or not (isinstance(w, int | float) and math.isfinite(w) and w >= 0):
            raise ValueError(f"data_shm_wait_s must be >= 0 s, got {w!r}")
        if self.zenoh_log not in ("trace", "debug", "info", "warn", "error", "off"):
            raise ValueError(f"zenoh_log must be trace|debug|info|warn|error|off, got {self.zenoh_log!r}")

    def to_json(self) -> str:
        """These parameters as JSON (how the launcher hands them to the router process)."""
        return json.dumps(dataclasses.asdict(self))

    @classmethod
    def from_json(cls, text: str) -> TransportParams:
        """Parameters from :meth:`to_json`'s output; unknown keys raise ``ValueError``."""
        values = json.loads(text)
        known = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(values) - known)
        if unknown:
            raise ValueError(f"unknown transport parameter {unknown[0]!r}")
        return cls(**values)
