# ruff: noqa: E401, E701, E702  (a minimal upstream reproduction, kept terse)
import json
import sys
import time
import threading
import zenoh
c = zenoh.Config()
c.insert_json5("mode", '"client"')
c.insert_json5("connect/endpoints", json.dumps([sys.argv[1]]))
c.insert_json5("scouting/multicast/enabled", "false")
c.insert_json5("transport/shared_memory/enabled", "false" if __import__("os").environ.get("KM_SHM") == "0" else "true")
c.insert_json5("transport/link/tx/lease", __import__("os").environ.get("KM_LEASE", "1000"))
stats = {"ok": 0, "mix": 0}
lock = threading.Lock()
def cb(s):
    k = str(s.key_expr); tag = s.payload.to_bytes().split(b"|", 1)[0].decode()
    with lock:
        if tag == k: stats["ok"] += 1
        else:
            stats["mix"] += 1
            if stats["mix"] <= 3: print("MIX", k, "carries", tag, flush=True)
with zenoh.open(c) as z:
    s = z.declare_subscriber("km/**", cb)
    time.sleep(float(sys.argv[2]))
    print(json.dumps(stats), flush=True)
