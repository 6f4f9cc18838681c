"""The bench's command protocol: run states, the reply envelope, the query server, dataclass <-> JSON.

One module owns what travels besides the sample blocks (:mod:`bench.transport.codec`):

* :class:`RunState`: the states a node reports for its run (``cmd/run_status``, ``status``);
* the reply envelope of every command: ``{"ok": true, "node": ..., "command": ..., "result": ...}`` or,
  as an error reply, ``{"ok": false, "node": ..., "command": ..., "error": "..."}``
  (:func:`encode_reply`, :func:`decode_reply`);
* :class:`QueryServer`: one queryable served on its own thread (zenoh's callbacks never block), replying
  JSON or raw bytes (a block);
* :func:`to_json` / :func:`from_json`: a frozen dataclass as a JSON object and back, validated from the
  dataclass's own field types, so a request schema is written once (the run specification's is
  :class:`bench.runs.setup.RunSpec`).
"""

from __future__ import annotations

import dataclasses
import enum
import json
import logging
import threading
import types
import typing
from collections.abc import Callable, Mapping
from typing import Any

import numpy as np
import zenoh

from bench.transport.params import TransportParams

log = logging.getLogger(__name__)


class CommandError(RuntimeError):
    """A command or status query that failed: no reply, an error reply, or an invalid reply."""


class RunState(enum.StrEnum):
    """A node's run state, as reported by ``cmd/run_status`` (``state``) and in its status."""

    IDLE = "idle"
    """No run yet; the node takes runs."""
    ARMED = "armed"
    """``start_run`` accepted; waiting for the first block (or, at the source, about to stream)."""
    RUNNING = "running"
    DONE = "done"
    """Every block of the run processed and, by a producer, confirmed by the router."""
    ERROR = "error"
    """The run failed at this node; ``error`` names the cause."""
    ABORTED = "aborted"
    """``cmd/abort_run``, or superseded by a new ``start_run``."""

    @property
    def active(self) -> bool:
        return self in (RunState.ARMED, RunState.RUNNING)


# ----------------------------------------------------------------------------------- reply envelope
def json_default(obj: Any) -> Any:
    """JSON for numpy scalars/arrays, enums and sets in status and command results."""
    if isinstance(obj, enum.Enum):
        return obj.value
    if hasattr(obj, "tolist"):
        return obj.tolist()
    if isinstance(obj, set | frozenset):
        return sorted(obj)
    raise TypeError(f"{type(obj).__name__} is not JSON serialisable")


def encode_reply(node: str, command: str, result: Any = None, error: str | None = None) -> str:
    """The reply envelope as JSON text: a result, or (``error`` given) an error naming the cause."""
    base = {"node": node, "command": command}
    if error is not None:
        return json.dumps({**base, "ok": False, "error": error}, default=json_default)
    return json.dumps({**base, "ok": True, "result": result}, default=json_default)


def json_object(raw: bytes) -> dict[str, Any]:
    """``raw`` as one JSON object; ValueError naming what is wrong."""
    try:
        value = json.loads(raw)
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ValueError(f"not JSON: {exc}") from None
    if not isinstance(value, dict):
        raise ValueError(f"not a JSON object but {type(value).__name__}")
    return value


def decode_object(payload: bytes, what: str) -> dict[str, Any]:
    """A reply payload that must be one JSON object (the ``status`` reply); CommandError naming ``what``."""
    try:
        return json_object(payload)
    except ValueError as exc:
        raise CommandError(f"{what}: reply is {exc}") from None


def decode_reply(payload: bytes, is_error_reply: bool, what: str) -> Any:
    """The ``result`` of a reply envelope.

    Raises
    ------
    CommandError
        naming ``what`` when the payload is not a JSON object, or the reply is an error (with its cause).
    """
    body = decode_object(payload, what)
    if is_error_reply or body.get("ok") is not True:
        raise CommandError(f"{what} failed: {body.get('error', body)}")
    return body.get("result")


def decode_zenoh_reply(reply: zenoh.Reply, what: str) -> Any:
    """:func:`decode_reply` of a zenoh reply (``ok`` or ``err``)."""
    sample = reply.ok if reply.ok is not None else reply.err
    return decode_reply(sample.payload.to_bytes(), reply.ok is None, what)


def decode_zenoh_status(reply: zenoh.Reply, what: str) -> dict[str, Any]:
    """A ``status`` reply: the node's status object itself (no envelope); CommandError for an error reply."""
    if reply.ok is None:
        raise CommandError(f"{what} failed: {reply.err.payload.to_bytes()[:200]!r}")
    return decode_object(reply.ok.payload.to_bytes(), what)


def parse_payload(raw: bytes | None) -> dict[str, Any]:
    """A query's JSON object payload (empty: ``{}``); ValueError naming what is wrong."""
    if raw is None or not raw.strip():
        return {}
    try:
        return json_object(raw)
    except ValueError as exc:
        raise ValueError(f"payload is {exc}") from None


# ----------------------------------------------------------------------------------- query server
Served = tuple[bool, str, "bytes | str"]
"""What a query handler returns: (ok, reply key, payload); an error reply when not ok."""


class QueryServer:
    """Serve one queryable on its own thread; ``serve(key, payload bytes) -> (ok, reply_key, payload)``.

    A handler that raises gives an error reply naming the exception (and is logged): a bug in a handler
    never kills the server thread.
    """

    def __init__(self, session: zenoh.Session, key_expr: str, serve: Callable[[str, bytes | None], Served],
                 capacity: int = 16, join_timeout_s: float = TransportParams.thread_join_timeout_s):
        self._serve = serve
        self.join_timeout_s = join_timeout_s
        self._queryable = session.declare_queryable(key_expr, zenoh.handlers.FifoChannel(capacity))
        self._thread = threading.Thread(target=self._drain, args=(self._queryable.handler,),
                                        name=f"queryable {key_expr}", daemon=True)
        self._thread.start()

    def _drain(self, handler: Any) -> None:
        while True:
            try:
                query = handler.recv()
            except zenoh.ZError:
                return
            # `with` drops the query after the reply: the querier's get() ends only then.
            with query:
                key = str(query.key_expr)
                try:
                    raw = query.payload.to_bytes() if query.payload is not None else None
                    ok, reply_key, payload = self._serve(key, raw)
                except Exception as exc:
                    log.exception("serving %s failed", key)
                    ok, reply_key, payload = False, "", json.dumps({"ok": False, "error": f"internal error: {exc!r}"})
                try:
                    if ok:
                        query.reply(reply_key, payload)
                    else:
                        query.reply_err(payload)
                except zenoh.ZError as exc:
                    log.warning("cannot reply to %s: %s", key, exc)

    def close(self) -> None:
        if self._queryable is not None:
            self._queryable.undeclare()
            self._queryable = None
            if threading.current_thread() is not self._thread:
                self._thread.join(self.join_timeout_s)


# ----------------------------------------------------------------------------------- dataclass <-> JSON
def to_json(obj: Any) -> dict[str, Any]:
    """A dataclass instance as JSON-able values (arrays as lists of float: float64 round-trips exactly)."""
    out: dict[str, Any] = {}
    for f in dataclasses.fields(obj):
        v = getattr(obj, f.name)
        if isinstance(v, np.ndarray):
            v = [float(x) for x in v]
        elif isinstance(v, enum.Enum):
            v = v.value
        elif isinstance(v, np.generic):
            v = v.item()
        out[f.name] = v
    return out


def _is_number(v: Any) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool)


def _convert(name: str, tp: Any, v: Any) -> Any:
    """``v`` as field type ``tp`` (str, bool, int, float, an Enum, np.ndarray, or X | None)."""
    origin = typing.get_origin(tp)
    if origin in (typing.Union, types.UnionType):
        args = [a for a in typing.get_args(tp) if a is not type(None)]
        if v is None and len(args) < len(typing.get_args(tp)):
            return None
        if len(args) != 1:
            raise TypeError(f"field {name}: unsupported type {tp}")
        tp = args[0]
    if v is None:
        raise ValueError(f"{name} must not be null")
    if isinstance(tp, type) and issubclass(tp, enum.Enum):
        try:
            return tp(v)
        except ValueError:
            raise ValueError(f"{name} must be one of {', '.join(repr(m.value) for m in tp)}, got {v!r}") from None
    if tp is bool:
        if not isinstance(v, bool):
            raise ValueError(f"{name} must be true or false, got {v!r}")
        return v
    if tp is int:
        if isinstance(v, bool) or not isinstance(v, int):
            raise ValueError(f"{name} must be an integer, got {v!r}")
        return v
    if tp is float:
        if not _is_number(v):
            raise ValueError(f"{name} must be a number, got {v!r}")
        return float(v)
    if tp is str:
        if not isinstance(v, str):
            raise ValueError(f"{name} must be a string, got {v!r}")
        return v
    if tp is np.ndarray:
        if not isinstance(v, list) or not all(_is_number(x) for x in v):
            raise ValueError(f"{name} must be a list of numbers, got {v!r}")
        return np.asarray(v, dtype=float)
    raise TypeError(f"field {name}: unsupported type {tp}")


def from_json(cls: type, d: Any, prefix: str) -> Any:
    """An instance of dataclass ``cls`` from :func:`to_json`'s output, checked against the field types.

    Fields with a default may be missing. Further checks belong in ``cls.__post_init__`` (ValueError).

    Raises
    ------
    ValueError
        naming ``prefix.field`` for an unknown or missing field or a value of the wrong type.
    """
    if not isinstance(d, Mapping):
        raise ValueError(f"{prefix} must be a JSON object, got {type(d).__name__}")
    fields = dataclasses.fields(cls)
    names = [f.name for f in fields]
    unknown = sorted(set(d) - set(names))
    if unknown:
        raise ValueError(f"unknown {prefix} field {unknown[0]!r} (known: {', '.join(names)})")
    hints = typing.get_type_hints(cls)
    kwargs = {}
    for f in fields:
        if f.name not in d:
            if f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING:
                raise ValueError(f"{prefix} has no field {f.name!r}")
            continue
        kwargs[f.name] = _convert(f"{prefix}.{f.name}", hints[f.name], d[f.name])
    return cls(**kwargs)


def json_schema(cls: type, title: str | None = None) -> dict[str, Any]:
    """A JSON schema (draft 2020-12) of dataclass ``cls`` as :func:`to_json` writes it (for the docs)."""
    hints = typing.get_type_hints(cls)

    def schema(tp: Any) -> dict[str, Any]:
        origin = typing.get_origin(tp)
        if origin in (typing.Union, types.UnionType):
            return {"anyOf": [schema(a) for a in typing.get_args(tp)]}
        if tp is type(None):
            return {"type": "null"}
        if isinstance(tp, type) and issubclass(tp, enum.Enum):
            return {"enum": [m.value for m in tp]}
        simple = {bool: "boolean", int: "integer", float: "number", str: "string"}
        if tp in simple:
            return {"type": simple[tp]}
        if tp is np.ndarray:
            return {"type": "array", "items": {"type": "number"}}
        raise TypeError(f"unsupported type {tp}")

    props = {f.name: schema(hints[f.name]) for f in dataclasses.fields(cls)}
    required = [f.name for f in dataclasses.fields(cls)
                if f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING]
    return {"$schema": "https://json-schema.org/draft/2020-12/schema", "title": title or cls.__name__,
            "type": "object", "properties": props, "required": required, "additionalProperties": False}
