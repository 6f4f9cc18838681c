"""Helpers for tests of processes that talk over the bench's transport (loopback, random ports)."""

from __future__ import annotations

import dataclasses
import socket
import sys
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

import zenoh

from bench.transport.session import TransportParams, open_session


def free_port() -> int:
    """A TCP port on 127.0.0.1 that was free a moment ago."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def loopback_params(port: int | None = None, **overrides: Any) -> TransportParams:
    """The default ``[transport]`` with the rendezvous on ``tcp/127.0.0.1:<port>`` (default: a free port)."""
    port = free_port() if port is None else port
    return dataclasses.replace(TransportParams(), rendezvous=f"tcp/127.0.0.1:{port}", **overrides)


@contextmanager
def router(params: TransportParams, bench: str = "test") -> Iterator[zenoh.Session]:
    """An in-process rendezvous router listening on ``params.rendezvous``."""
    with open_session(params, bench, mode="router") as session:
        yield session


def demo_argv(bench: str, endpoint: str, *args: str) -> list[str]:
    """Command line of the synthetic stream node :mod:`bench.transport.demo` connected to ``endpoint``."""
    return [sys.executable, "-m", "bench.transport.demo", "--bench", bench, "--connect", endpoint, *args]
