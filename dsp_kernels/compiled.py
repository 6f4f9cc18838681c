"""The first call of every compiled kernel (numba): timed, and announced while it compiles.

The compiled code is cached on disk (numba ``cache=True``, next to the kernel's file or in numba's user
cache directory). The first call after an install compiles it (a few seconds); while that takes longer
than :data:`COMPILE_NOTICE_AFTER_S`, a WARNING log line says so. :data:`first_call_s` holds each
kernel's first-call duration in this process [s] (compile or cache load), for the benchmarks.
"""

from __future__ import annotations

import logging
import threading
import time

log = logging.getLogger(__name__)

#: A first call still running after this long [s] is compiling, not loading the cache: say so.
COMPILE_NOTICE_AFTER_S = 0.5

#: Duration of each kernel's first call in this process [s], by kernel name (compile or cache load).
first_call_s: dict[str, float] = {}

_first_lock = threading.Lock()


def call(kernel, name: str, *args) -> None:
    """Call ``kernel``; its first call in this process is timed, and announced while it compiles."""
    call_value(kernel, name, *args)


def call_value(kernel, name: str, *args):
    """:func:`call` returning the kernel's value."""
    if name not in first_call_s:
        with _first_lock:
            if name not in first_call_s:
                notice = threading.Timer(COMPILE_NOTICE_AFTER_S, log.warning,
                                         (f"preparing the compiled kernel {name} (numba compiles it on the first "
                                          "run after an install, a few seconds; cached on disk for the next "
                                          "runs) ...",))
                notice.daemon = True
                t0 = time.perf_counter()
                notice.start()
                try:
                    value = kernel(*args)
                finally:
                    notice.cancel()
                first_call_s[name] = time.perf_counter() - t0
                return value
    return kernel(*args)


def warm_up() -> float:
    """Make this process's first kernel call cheap: one tiny compiled call, which loads numba's dispatch
    and type machinery (about 0.3 s, once per process; each kernel's own cache load after it takes a few
    ms). A node calls it while it starts, so its first run does not stall on it. Returns its time [s]."""
    import numpy as np

    from dsp_kernels.normal import NormalStream

    t0 = time.perf_counter()
    NormalStream(0).fill(np.zeros((1, 1)))
    return time.perf_counter() - t0
