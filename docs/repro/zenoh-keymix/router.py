# ruff: noqa: E401, E701, E702  (a minimal upstream reproduction, kept terse)
import json
import sys
import time
import zenoh
c = zenoh.Config()
c.insert_json5("mode", '"router"')
c.insert_json5("listen/endpoints", json.dumps([sys.argv[1]]))
c.insert_json5("scouting/multicast/enabled", "false")
c.insert_json5("transport/shared_memory/enabled", "false" if __import__("os").environ.get("KM_SHM") == "0" else "true")
c.insert_json5("transport/link/tx/lease", __import__("os").environ.get("KM_LEASE", "1000"))
with zenoh.open(c) as z:
    while True:
        time.sleep(1)
