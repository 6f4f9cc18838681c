"""A node's shared-memory pool for the blocks it puts on the bench's private data router.

On the data router (loopback, one host, ``docs/topics.md``, "Observers") a block need not be copied
through two TCP links: the producer copies the encoded block once into a zenoh shared-memory buffer, the
router and the consumers pass a reference to it, and each consumer copies it out once
(``sample.payload.to_bytes()``, as for any payload). A consumer whose session has no shared memory (a
test's plain session, another host) gets the bytes from its router as usual: zenoh converts.

The pool is small on purpose (``[transport] data_shm_pool_mib``): it holds only the blocks in flight. A
block that does not find room, even after a garbage collection of the buffers the consumers have
released, goes as ordinary bytes on the same publisher (same link and priority, so in order), where
zenoh's BLOCK congestion control applies its back-pressure as before. Nothing waits on the pool, so it
cannot dead-lock a node whose consumers are behind.

Zenoh's shared-memory API is marked unstable in zenoh-python 1.x; if the pool cannot be created (no
``/dev/shm``, a zenoh without it), the node logs it once and sends ordinary bytes.
"""

from __future__ import annotations

import logging
import threading
from collections.abc import Callable
from typing import Any

import zenoh

log = logging.getLogger(__name__)


class ShmPool:
    """Put payloads through a zenoh shared-memory provider of ``size_bytes`` (created on first use).

    One pool serves all the publishers of a node (thread-safe). :meth:`put` never blocks on the pool:
    a payload that does not fit goes as bytes (:attr:`fallbacks` counts those).
    """

    def __init__(self, size_bytes: int, owner: str = ""):
        if size_bytes < 1:
            raise ValueError(f"shared-memory pool size must be >= 1 byte, got {size_bytes}")
        self.size_bytes = int(size_bytes)
        self.owner = owner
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
        return {"size_bytes": self.size_bytes, "blocks": self.blocks, "fallbacks": self.fallbacks}
