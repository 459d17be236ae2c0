"""Queries and liveliness tokens through `teleop proxy` (stock eclipse-zenoh).

    python proxy-graph.py ENDPOINT b OUT   # side b: a queryable on svc/echo, a token robots/r1 (declared, then undeclared)
    python proxy-graph.py ENDPOINT a OUT   # side a: 3 queries on svc/echo, a liveliness subscriber on robots/**

Side b waits for a put on `proxy-test/hello` (side a's, through the proxy) before its
token; each side writes JSON to OUT with UNIX times (s): b `declared`, `undeclared`; a the
queries' replies and round trips (ms) and the token events it saw.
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
if side == "b":
    hello = threading.Event()
    q = s.declare_queryable(
        "svc/echo",
        lambda q: q.reply(q.key_expr, b"pong:" + (bytes(q.payload.to_bytes()) if q.payload else b"")),
        complete=True,
    )
    hs = s.declare_subscriber("proxy-test/hello", lambda sample: hello.set())
    if not hello.wait(30):
        raise SystemExit("no hello from side a")
    report["declared"] = time.time()
    tok = s.liveliness().declare_token("robots/r1")
    time.sleep(1.0)
    report["undeclared"] = time.time()
    tok.undeclare()
    time.sleep(3.0)  # side a asks its queries meanwhile
else:
    events = []
    ls = s.liveliness().declare_subscriber(
        "robots/**", lambda smp: events.append([str(smp.key_expr), str(smp.kind), time.time()]), history=True
    )
    hello = s.declare_publisher("proxy-test/hello")
    queries = []
    for i in range(40):
        hello.put(b"hello")
        time.sleep(0.05)
        if events:
            break
    for i in range(3):
        t0 = time.time()
        replies = list(s.get("svc/echo", payload=b"ping%d" % i, timeout=5))
        queries.append({
            "replies": [bytes(r.ok.payload.to_bytes()).decode() for r in replies if r.ok is not None],
            "round_trip_ms": (time.time() - t0) * 1e3,
        })
    deadline = time.time() + 5
    while time.time() < deadline and len(events) < 2:
        time.sleep(0.05)
    report = {"queries": queries, "tokens": events}
with open(out, "w") as f:
    json.dump(report, f)
print("done", flush=True)
s.close()
