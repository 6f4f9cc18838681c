"""JSON schemas of the run protocol: the ``start_run`` request and every reply a node gives.

Enough to write a node for a real device that speaks the protocol, and what ``bench conformance``
checks a running node against. The run specification's schema is generated from its dataclass
(:class:`bench.runs.setup.RunSpec`, :func:`bench.transport.protocol.json_schema`); the rest is written
here once. ``python -m bench.nodes.topics_doc docs/topics.md`` puts them into the docs.
"""

from __future__ import annotations

import json
from typing import Any

from bench.nodes.common import RUN_ID_MAX_LEN
from bench.runs.setup import RunSpec
from bench.transport.protocol import RunState, json_schema

DRAFT = "https://json-schema.org/draft/2020-12/schema"
NUMBER_OR_NULL = {"type": ["number", "null"]}
STATES = [s.value for s in RunState]


def _object(title: str, props: dict[str, Any], required: list[str], extra: bool = True) -> dict[str, Any]:
    return {"$schema": DRAFT, "title": title, "type": "object", "properties": props, "required": required,
            "additionalProperties": extra}


RUN_SPEC = json_schema(RunSpec, "RunSpec")
"""One run of the campaign (``spec`` of ``start_run``)."""

START_RUN = _object("start_run request", {
    "run_id": {"type": "string", "minLength": 1, "maxLength": RUN_ID_MAX_LEN,
               "description": "carried by every block of the run"},
    "config_toml": {"type": "string", "description": "the effective config as TOML (any subset of the defaults)"},
    "spec": {k: v for k, v in RUN_SPEC.items() if k != "$schema"},
    "duration_s": {"type": "number", "exclusiveMinimum": 0, "description": "length of the run [s]"},
    "block_size": {"type": "integer", "minimum": 1, "description": "samples per block [-]"},
}, ["run_id", "config_toml", "spec", "duration_s", "block_size"], extra=False)

RUN_RECORD = _object("run record", {
    "run_id": {"type": "string"},
    "spec": {"type": "string", "description": "the run's name"},
    "state": {"enum": STATES},
    "error": {"type": ["string", "null"], "description": "the cause, when state is error or aborted"},
    "n_total": {"type": "integer", "description": "samples of the run per full-rate stream"},
    "samples": {"type": "integer", "description": "full-rate samples processed so far"},
    "stage_s": {"type": "number", "description": "wall time in the node's library objects [s]"},
    "stage_cpu_s": {"type": "number", "description": "thread CPU time in the node's library objects [s] (optional)"},
    "wall_s": NUMBER_OR_NULL,
    "published": {"type": "object", "additionalProperties": {"type": "integer"},
                  "description": "samples published per output stream name (producers)"},
    "streams": {"type": "object", "description": "per input stream path: blocks, samples, last (consumers)",
                "additionalProperties": _object("input counters", {
                    "blocks": {"type": "integer"}, "samples": {"type": "integer"}, "last": {"type": "boolean"}},
                    ["blocks", "samples", "last"])},
    "schedule": {"type": "object", "additionalProperties": {"type": "integer"},
                 "description": "controller: where the run's segments begin (pretest, ramp, control, "
                                "measurement, end) [samples]"},
    "accuracy": {"type": ["object", "null"],
                 "description": "controller, once done: the control accuracy reached (null: open loop)"},
}, ["run_id", "spec", "state", "error", "n_total", "samples", "stage_s", "wall_s"])

REPLIES: dict[str, dict[str, Any]] = {
    "start_run": _object("start_run result", {
        "run_id": {"type": "string"}, "state": {"const": RunState.ARMED.value}, "n_total": {"type": "integer"},
        "crest_factor": {"type": ["array", "null"], "items": {"type": "number"},
                         "description": "controller: multi-sine crest factor per direction (open loop)"},
        "schedule": {"type": "object", "additionalProperties": {"type": "integer"},
                     "description": "controller: where the run's segments begin [samples]"},
    }, ["run_id", "state", "n_total"]),
    "run_status": _object("run_status result", {
        "node": {"type": "string"}, "run": {"anyOf": [RUN_RECORD, {"type": "null"}]},
    }, ["node", "run"]),
    "abort_run": _object("abort_run result", {
        "aborted": {"type": "boolean"}, "run_id": {"type": ["string", "null"]},
    }, ["aborted", "run_id"]),
    "shutdown": _object("shutdown result", {"stopping": {"const": True}}, ["stopping"]),
}
"""The ``result`` of each command every bench node serves."""

ENVELOPE = {"$schema": DRAFT, "title": "command reply", "oneOf": [
    _object("success", {"ok": {"const": True}, "node": {"type": "string"}, "command": {"type": "string"},
                        "result": {}}, ["ok", "node", "command", "result"], extra=False),
    _object("error reply", {"ok": {"const": False}, "node": {"type": "string"}, "command": {"type": "string"},
                            "error": {"type": "string"}}, ["ok", "error"], extra=False),
]}
"""Every command reply (``error``: an error reply naming the cause)."""

STATUS = _object("status reply", {
    "bench": {"type": "string"}, "node": {"type": "string"},
    "state": {"type": "string", "description": "starting, ready, idle, then '<run state> <run_id>', stopped"},
    "commands": {"type": "array", "items": {"type": "string"}},
    "publishers": {"type": "object"}, "subscribers": {"type": "object"},
    "run": {"anyOf": [RUN_RECORD, {"type": "null"}]},
}, ["bench", "node", "state", "commands", "publishers", "subscribers"])
"""A node's ``status`` reply (no envelope)."""


def render_section() -> str:
    """The generated protocol section of ``docs/topics.md``."""
    parts = [BEGIN, ""]
    for title, schema in (("`start_run` request", START_RUN), ("Command reply envelope", ENVELOPE),
                          *((f"`{name}` result", s) for name, s in REPLIES.items()), ("`status` reply", STATUS)):
        parts += [f"#### {title}", "", "```json", json.dumps(schema, indent=1), "```", ""]
    parts.append(END)
    return "\n".join(parts)


BEGIN = "<!-- protocol:begin (generated by python -m bench.nodes.topics_doc; do not edit) -->"
END = "<!-- protocol:end -->"
