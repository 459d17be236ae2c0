"""Messages of two sizes through `teleop proxy` (stock eclipse-zenoh).

    python proxy-sizes.py ENDPOINT a OUT   # waits for b's hello, then 3 × 2,000 bytes on demo/big and other/big, 5 × 10 bytes on demo/small, then demo/done
    python proxy-sizes.py ENDPOINT b OUT   # counts what arrives on demo/** and other/** until demo/done (10 s at most)
"""
import json
import sys
import threading
import time

import zenoh

endpoint, side, out = sys.argv[1], sys.argv[2], sys.argv[3]
c = zenoh.Config()
c.insert_json5("mode", '"peer"')
c.insert_json5("scouting/multicast/enabled", "false")
c.insert_json5("connect/endpoints", f'["{endpoint}"]')
s = zenoh.open(c)
report = {}
if side == "a":
    hello = threading.Event()
    hs = s.declare_subscriber("proxy-test/hello", lambda sample: hello.set())
    if not hello.wait(30):
        raise SystemExit("no hello from side b")
    for _ in range(3):
        s.put("demo/big", b"x" * 2000)
        s.put("other/big", b"x" * 2000)
    for _ in range(5):
        s.put("demo/small", b"y" * 10)
    time.sleep(0.2)
    s.put("demo/done", b"done")
else:
    got = []
    done = threading.Event()

    def on(sample):
        k = str(sample.key_expr)
        got.append([k, len(sample.payload.to_bytes())])
        if k == "demo/done":
            done.set()

    subs = [s.declare_subscriber(k, on) for k in ("demo/**", "other/**")]
    hello = s.declare_publisher("proxy-test/hello")
    start = time.time()
    while not done.is_set() and time.time() - start < 10:
        hello.put(b"hello")
        done.wait(0.1)
    report = {"got": got}
with open(out, "w") as f:
    json.dump(report, f)
s.close()
