"""A stock Zenoh publisher behind `teleop proxy` (side a): waits for the subscriber's hello
(it came through the proxy from side b, so the proxy knows the subscriber), then puts N
messages on KEY at RATE Hz, each `<Q i><q send time, UNIX ns>` with an attachment.

    python proxy-pub.py ENDPOINT KEY N RATE
"""
import struct
import sys
import threading
import time

import zenoh

endpoint, key, n, rate = sys.argv[1], sys.argv[2], int(sys.argv[3]), float(sys.argv[4])
c = zenoh.Config()
c.insert_json5("mode", '"peer"')
c.insert_json5("scouting/multicast/enabled", "false")
c.insert_json5("connect/endpoints", f'["{endpoint}"]')
s = zenoh.open(c)
hello = threading.Event()
sub = s.declare_subscriber("proxy-test/hello", lambda sample: hello.set())
if not hello.wait(30):
    print("no hello from side b", flush=True)
    sys.exit(1)
p = s.declare_publisher(key)
t0 = time.perf_counter()
for i in range(n):
    while time.perf_counter() < t0 + i / rate:
        pass
    p.put(struct.pack("<Qq", i, time.time_ns()), attachment=b"att")
print(f"sent {n} in {time.perf_counter() - t0:.3f} s", flush=True)
s.close()
