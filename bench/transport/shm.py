"""A node's shared-memory pool for the blocks it puts on the bench's private data router.

On the data router (loopback, one host, ``docs/topics.md``, "Observers") a block need not be copied
through two TCP links: the producer copies the encoded block once into a zenoh shared-memory buffer, the
router and the consumers pass a reference to it, and each consumer copies it out once
(``sample.payload.to_bytes()``, as for any payload). A consumer whose session has no shared memory (a
test's plain session, another host) gets the bytes from its router as usual: zenoh converts.

The pool is small on purpose (``[transport] data_shm_pool_mib``): it holds only the blocks in flight. A
block that does not find room waits up to ``[transport] data_shm_wait_s`` for the consumers to release
buffers (garbage-collecting them every ``data_shm_wait_poll_s``): that is back-pressure from the slowest
consumer, which sets the pipeline's pace anyway, and it keeps the block in shared memory (through TCP
instead, a 1.15 MB block cost the producer, the router and each consumer several times the CPU). A block
still without room after the wait goes as ordinary bytes on the same publisher (same link and priority,
so in order), where zenoh's BLOCK congestion control applies its back-pressure as before. The wait is
bounded, so the pool cannot dead-lock a node whose consumers are stuck.

Zenoh's shared-memory API is marked unstable in zenoh-python 1.x; if the pool cannot be created (no
``/dev/shm``, a zenoh without it), the node logs it once and sends ordinary bytes.
"""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Callable
from typing import Any

import zenoh

log = logging.getLogger(__name__)


class ShmPool:
    """Put payloads through a zenoh shared-memory provider of ``size_bytes`` (created on first use).

    One pool serves all the publishers of a node (thread-safe). :meth:`put` waits at most ``wait_s``
    [s] for room, polling every ``poll_s`` [s]; a payload that still does not fit goes as bytes
    (:attr:`fallbacks` counts those).
    """

    def __init__(self, size_bytes: int, owner: str = "", wait_s: float = 0.0, poll_s: float = 0.001):
        if size_bytes < 1:
            raise ValueError(f"shared-memory pool size must be >= 1 byte, got {size_bytes}")
        if not (wait_s >= 0.0 and poll_s > 0.0):
            raise ValueError(f"shared-memory pool wait must be >= 0 and its poll > 0 s, got {wait_s}, {poll_s}")
        self.size_bytes = int(size_bytes)
        self.owner = owner
        self.wait_s, self.poll_s = float(wait_s), float(poll_s)
        self.waits = 0
        """Payloads that waited for room before they went through shared memory."""
        self._provider: Any = None
        self._failed = False
        self._lock = threading.Lock()
        self.blocks = 0
        """Payloads sent through shared memory."""
        self.fallbacks = 0
        """Payloads sent as bytes because the pool was full (or the payload larger than the pool)."""

    def _get_provider(self) -> Any:
        if self._provider is None and not self._failed:
            try:
                self._provider = zenoh.shm.ShmProvider.default_backend(self.size_bytes)
            except Exception as exc:  # zenoh.ZError, or a build without the API
                self._failed = True
                log.warning("%s: no shared-memory pool of %d bytes (%s); the data path sends bytes",
                            self.owner or "node", self.size_bytes, exc)
        return self._provider

    def _alloc(self, n: int) -> Any:
        """A buffer of ``n`` bytes, or None (counted: :attr:`blocks` or :attr:`fallbacks`)."""
        with self._lock:
            buf = self._try_alloc(n)
            if buf is None and n <= self.size_bytes and self._provider is not None and self.wait_s > 0:
                deadline = time.monotonic() + self.wait_s
                while buf is None and time.monotonic() < deadline:
                    time.sleep(self.poll_s)  # the consumers release buffers as they copy them out
                    buf = self._try_alloc(n)
                if buf is not None:
                    self.waits += 1
            if buf is None:
                self.fallbacks += 1
            else:
                self.blocks += 1
            return buf

    def _try_alloc(self, n: int) -> Any:
        provider = self._get_provider()
        if provider is None or n > self.size_bytes:
            return None
        try:
            return provider.alloc(n)
        except zenoh.ZError:  # full: reclaim what the consumers have released, once
            provider.garbage_collect()
            try:
                return provider.alloc(n)
            except zenoh.ZError:
                return None

    def put(self, put: Callable[[Any], None], payload: bytes) -> bool:
        """``put`` the payload through shared memory if it fits, else as bytes; whether it went by SHM."""
        buf = self._alloc(len(payload))
        if buf is None:
            put(payload)
            return False
        buf[:] = payload
        put(buf)
        return True

    def status(self) -> dict[str, int]:
        """Counters for the node's status reply."""
        # (no "bytes available": released buffers return only at the next garbage collection, so the
        # provider's figure reads 0 once the pool has cycled)
        return {"size_bytes": self.size_bytes, "blocks": self.blocks, "fallbacks": self.fallbacks,
                "waits": self.waits}
