# ruff: noqa: E401, E701, E702  (a minimal upstream reproduction, kept terse)
import json
import os
import sys
import time
import zenoh
c = zenoh.Config()
c.insert_json5("mode", '"client"')
c.insert_json5("connect/endpoints", json.dumps([sys.argv[1]]))
c.insert_json5("scouting/multicast/enabled", "false")
c.insert_json5("transport/shared_memory/enabled", "false" if __import__("os").environ.get("KM_SHM") == "0" else "true")
c.insert_json5("transport/link/tx/lease", os.environ.get("KM_LEASE", "1000"))
keys = [f"km/node{i//3}/stream{i%3}" for i in range(6)]
pad = b"x" * 20000
block = zenoh.CongestionControl.BLOCK
with zenoh.open(c) as z:
    if os.environ.get("KM_PUT"):  # session.put on the key string, no declared publishers
        pubs = [None] * 6
    else:
        pubs = [z.declare_publisher(k, congestion_control=block, reliability=zenoh.Reliability.RELIABLE) for k in keys]
    n = 0
    t_end = time.time() + float(sys.argv[2])
    while time.time() < t_end:
        for k, p in zip(keys, pubs, strict=False):
            payload = k.encode() + b"|" + str(n).encode() + b"|" + pad
            if p is None:
                z.put(k, payload, congestion_control=block)
            else:
                p.put(payload)
        n += 1
        time.sleep(0.002)
