"""Regenerate or check the generated sections of ``docs/topics.md``: the dataflow graph's node and
stream tables (:mod:`bench.nodes.graph`) and the protocol's JSON schemas (:mod:`bench.nodes.schemas`).

``python -m bench.nodes.topics_doc docs/topics.md`` rewrites them; ``--check`` exits 1 when the file
differs (a test runs it).
"""

from __future__ import annotations

import argparse
import sys

from bench.nodes import graph, schemas

SECTIONS = ((graph.BEGIN, graph.END, graph.render_section), (schemas.BEGIN, schemas.END, schemas.render_section))


def splice(text: str, begin: str, end: str, section: str) -> str:
    """``text`` with the part from ``begin`` to ``end`` replaced by ``section`` (ValueError without them)."""
    try:
        head, rest = text.split(begin, 1)
        _, tail = rest.split(end, 1)
    except ValueError:
        raise ValueError(f"no generated section ({begin} ... {end})") from None
    return head + section + tail


def render(text: str) -> str:
    """``text`` with every generated section brought up to date."""
    for begin, end, make in SECTIONS:
        text = splice(text, begin, end, make())
    return text


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m bench.nodes.topics_doc", description=__doc__.split("\n\n")[0])
    ap.add_argument("doc", help="the Markdown file with the generated sections (docs/topics.md)")
    ap.add_argument("--check", action="store_true", help="exit 1 if the file differs from the code")
    args = ap.parse_args(argv)
    try:
        with open(args.doc, encoding="utf-8") as fh:
            text = fh.read()
        new = render(text)
    except (OSError, ValueError) as exc:
        print(f"topics_doc: error: {args.doc}: {exc}", file=sys.stderr)
        return 2
    if args.check:
        if new != text:
            print(f"topics_doc: {args.doc} differs from the code; run python -m bench.nodes.topics_doc {args.doc}",
                  file=sys.stderr)
            return 1
        return 0
    if new != text:
        with open(args.doc, "w", encoding="utf-8") as fh:
            fh.write(new)
    return 0


if __name__ == "__main__":
    sys.exit(main())
