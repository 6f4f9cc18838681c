"""``python -m bench.nodes platform|meter|estimator [options]``: one node process (as ``bench platform`` ...).

The executor and ``bench up`` start the nodes this way, so they do not depend on which commands the
``bench`` CLI registers; the commands live in :mod:`bench.nodes.entry`.
"""

from bench.nodes.entry import node_group

if __name__ == "__main__":
    node_group.main(prog_name="python -m bench.nodes")
