"""The bench's three node processes on Zenoh: platform, meter, estimator.

Each node is a thin adapter around the same library objects the in-process campaign uses
(``bench.runs.setup``, ``bench.runs.stages``): :mod:`bench.nodes.platform_node` (the source),
:mod:`bench.nodes.meter_node`, :mod:`bench.nodes.estimator_node`; :mod:`bench.nodes.common` holds the
stream layouts and the run protocol (``cmd/start_run``, ``cmd/run_status``, ``cmd/abort_run``).
Run one with ``bench platform|meter|estimator`` or ``python -m bench.nodes platform|meter|estimator``;
``bench.lab.node_executor.NodeExecutor`` starts all three and runs the campaign through them. The keys and
payloads are in ``docs/topics.md``.
"""
