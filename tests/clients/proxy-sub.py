"""A stock Zenoh subscriber behind `teleop proxy` (side b): subscribes to KEYEXPR, says
hello on `proxy-test/hello` every 100 ms until the first message comes, and writes one
line per message (`i delay_ms attachment`) to OUT once no message came for QUIET s (at
most LIMIT s in all).

    python proxy-sub.py ENDPOINT KEYEXPR OUT QUIET LIMIT [listen]

With `listen` it listens on ENDPOINT instead (a publisher connects to it directly: the
baseline without the proxy).
"""
import struct
import sys
import time

import zenoh

endpoint, keyexpr, out, quiet, limit = sys.argv[1], sys.argv[2], sys.argv[3], float(sys.argv[4]), float(sys.argv[5])
c = zenoh.Config()
c.insert_json5("mode", '"peer"')
c.insert_json5("scouting/multicast/enabled", "false")
mode = "listen" if len(sys.argv) > 6 and sys.argv[6] == "listen" else "connect"
c.insert_json5(f"{mode}/endpoints", f'["{endpoint}"]')
s = zenoh.open(c)
got = []
last = [None]


def on_sample(sample):
    i, t = struct.unpack("<Qq", bytes(sample.payload.to_bytes()))
    att = sample.attachment.to_bytes() if sample.attachment is not None else b""
    got.append((i, (time.time_ns() - t) / 1e6, bytes(att).decode()))
    last[0] = time.monotonic()


sub = s.declare_subscriber(keyexpr, on_sample)
hello = s.declare_publisher("proxy-test/hello")
start = time.monotonic()
while time.monotonic() - start < limit:
    if last[0] is None:
        hello.put(b"hello")
    elif time.monotonic() - last[0] > quiet:
        break
    time.sleep(0.1)
with open(out, "w") as f:
    for i, d, a in got:
        f.write(f"{i} {d} {a}\n")
print(f"received {len(got)}", flush=True)
s.close()
