"""Zenoh traffic shaped like rmw_zenoh's (docs/proxy-ros2.md), without ROS 2: liveliness
tokens in rmw_zenoh's layout, data on `<domain>/<topic>/<dds type>/<type hash>`, CDR payloads
(std_msgs/String, geometry_msgs/Twist) carrying (topic index, seq, send time) and rmw_zenoh's
33-byte attachment (int64 LE seq from 1, int64 LE source time ns, 16, a 16-byte GID).

pub: node (NN) and publisher (MP) tokens; waits for a put on `proxy-test/hello`; N messages
per topic at RATE Hz; withdraws its tokens. sub: node and subscription (MS) tokens; both data
keys; `@ros2_lv/**` with history; hello every 100 ms until the first message; stops QUIET s
after the last (LIMIT s at most). OUT (JSON): per topic the count (sub: delay p50/p99 ms,
attachments matching the payload, out-of-order arrivals) and each token not its own, with
when it appeared and disappeared (ms since start). --listen: listen on ENDPOINT instead;
--n 1000 --rate 100 --domain 0 --quiet 1.5 --limit 60 by default.

    python ros2-shaped.py ENDPOINT pub|sub OUT [--listen] [--n N] [--rate HZ] [--domain D] ...
"""
import argparse
import hashlib
import json
import math
import struct
import threading
import time

import zenoh

ap = argparse.ArgumentParser()
ap.add_argument("endpoint")
ap.add_argument("role", choices=["pub", "sub"])
ap.add_argument("out")
ap.add_argument("--listen", action="store_true")
ap.add_argument("--n", type=int, default=1000)
ap.add_argument("--domain", type=int, default=0)
for opt, default in [("--rate", 100.0), ("--quiet", 1.5), ("--limit", 60.0)]:
    ap.add_argument(opt, type=float, default=default)
a = ap.parse_args()

# (ROS name, DDS type name as rmw_zenoh writes it, type hash): String's from rmw_zenoh's
# docs/design.md; Twist's as public rmw_zenoh clients use it.
TOPICS = [("/chatter", "std_msgs::msg::dds_::String_",
           "RIHS01_df668c740482bbd48fb39d76a70dfd4bd59db1288021743503259e948f6b1a18"),
          ("/cmd_vel", "geometry_msgs::msg::dds_::Twist_",
           "RIHS01_9c45bf16fe0983d80e3cfe750d6835843d265a9a6c46bd2e609fcddde6fb8d2a")]
QOS = "::,10:,:,:,,"  # reliable, volatile, keep_last 10 (rmw_zenoh's default depth is 42)
CDR_LE = b"\x00\x01\x00\x00"

c = zenoh.Config()
c.insert_json5("mode", '"peer"')
c.insert_json5("scouting/multicast/enabled", "false")
c.insert_json5("listen/endpoints" if a.listen else "connect/endpoints", f'["{a.endpoint}"]')
s = zenoh.open(c)
zid = str(s.info.zid())
start = time.monotonic()
ms = lambda: round((time.monotonic() - start) * 1e3, 3)
node = "shaped_talker" if a.role == "pub" else "shaped_listener"
lv = f"@ros2_lv/{a.domain}/{zid}/0"
keys = [f"{a.domain}/{t.strip('/')}/{ty}/{h}" for t, ty, h in TOPICS]
kind = "MP" if a.role == "pub" else "MS"
toks = [f"{lv}/0/NN/%/%/{node}"] + [  # names mangled: `/` -> `%`
    f"{lv}/{10 + i}/{kind}/%/%/{node}/{t.replace('/', '%')}/{ty}/{h}/{QOS}"
    for i, (t, ty, h) in enumerate(TOPICS)]
# rmw_zenoh's GID is XXH3-128 of the token key; any 16 bytes fixed per entity do here.
gids = [hashlib.blake2b(k.encode(), digest_size=16).digest() for k in toks[1:]]
tokens = [s.liveliness().declare_token(k) for k in toks]

seen, lock = {}, threading.Lock()


def on_token(sample):
    k = str(sample.key_expr)
    with lock:
        if k.split("/")[2] == zid:
            return  # our own
        if sample.kind == zenoh.SampleKind.PUT:
            seen.setdefault(k, {"key": k, "appeared_ms": ms(), "disappeared_ms": None})
        elif k in seen:
            seen[k]["disappeared_ms"] = ms()


lsub = s.liveliness().declare_subscriber("@ros2_lv/**", on_token, history=True)


def encode(i, seq, ns):
    if i == 0:  # std_msgs/String: uint32 length (with the NUL), the chars, NUL
        text = f"{i} {seq} {ns}".encode() + b"\x00"
        return CDR_LE + struct.pack("<I", len(text)) + text
    # geometry_msgs/Twist: linear x y z, angular x y z (float64): index, seq, send time µs
    return CDR_LE + struct.pack("<6d", i, seq, ns // 1000, 0, 0, 0)


def decode(i, b):
    v = b[8:-1].decode().split() if i == 0 else struct.unpack("<6d", b[4:52])
    return int(v[1]), int(v[2]) * (1 if i == 0 else 1000)


def quantile(xs, p):  # the ceil(p n)-th smallest, as tests/tests/proxy.rs
    xs = sorted(xs)
    return xs[min(len(xs), max(1, math.ceil(p * len(xs)))) - 1] if xs else None


report = {"role": a.role, "zid": zid, "tokens_declared": toks, "topics": {}}
if a.role == "pub":
    hello = threading.Event()
    hsub = s.declare_subscriber("proxy-test/hello", lambda sample: hello.set())
    pubs = [s.declare_publisher(k) for k in keys]
    if not hello.wait(30):
        raise SystemExit("no hello on proxy-test/hello within 30 s")
    t0 = time.monotonic()
    for seq in range(1, a.n + 1):
        time.sleep(max(0.0, t0 + (seq - 1) / a.rate - time.monotonic()))
        for i, p in enumerate(pubs):
            ns = time.time_ns()
            p.put(encode(i, seq, ns), attachment=struct.pack("<qqB16s", seq, ns, 16, gids[i]))
    time.sleep(0.5)
    [t.undeclare() for t in tokens]
    report["topics"] = {t: {"key": k, "sent": a.n} for (t, _, _), k in zip(TOPICS, keys)}
    print(f"sent {a.n} on each topic", flush=True)
else:
    got, last = [[] for _ in TOPICS], [None]  # got: per topic (seq, delay ms, attachment ok)

    def on_data(i):
        def cb(sample):
            now = time.time_ns()
            seq, ns = decode(i, bytes(sample.payload.to_bytes()))
            att = sample.attachment.to_bytes() if sample.attachment is not None else b""
            ok = len(att) == 33 and struct.unpack("<qqB", att[:17])[0::2] == (seq, 16) and \
                abs(struct.unpack("<q", att[8:16])[0] - ns) < 1000  # Twist carries µs
            with lock:
                got[i].append((seq, (now - ns) / 1e6, ok))
                last[0] = time.monotonic()
        return cb

    subs = [s.declare_subscriber(k, on_data(i)) for i, k in enumerate(keys)]
    hello = s.declare_publisher("proxy-test/hello")
    while time.monotonic() - start < a.limit:
        if last[0] is None:
            hello.put(b"hello")
        elif time.monotonic() - last[0] > a.quiet:
            break
        time.sleep(0.1)
    for (t, _, _), k, g in zip(TOPICS, keys, got):
        d = [x[1] for x in g]
        report["topics"][t] = {"key": k, "received": len(g), "attachments_ok": sum(x[2] for x in g),
                               "delay_ms": {"p50": quantile(d, 0.5), "p99": quantile(d, 0.99)},
                               "out_of_order": sum(1 for x, y in zip(g, g[1:]) if y[0] < x[0])}
    print("received " + ", ".join(f"{t} {len(g)}" for (t, _, _), g in zip(TOPICS, got)), flush=True)
with lock:
    report["tokens_seen"] = sorted(seen.values(), key=lambda e: e["appeared_ms"])
with open(a.out, "w") as f:
    json.dump(report, f, indent=1)
s.close()
