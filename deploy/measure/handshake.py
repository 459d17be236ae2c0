#!/usr/bin/env python3
"""The floor under "lockstep at 2x in-process" (docs/measured.md): three processes of a
program with no teleop code (deploy/measure/floor, bin `handshake`: an authenticated Zenoh
session with the run's kit, a subscriber, a liveliness token and a liveliness subscriber with
history, one 64-byte message each way, close) started at once, against the three teleop
processes started by hand (10 ticks and 10 s of paper-free), `teleop up --clock sim` (10
ticks and 10 s) and `teleop sim`, alternating, N runs each after one warm-up round.

    cargo build --release -p teleop -p teleop-master -p teleop-slave -p teleop-channel-emulator
    (cd deploy/measure/floor && cargo build --release --locked --bin handshake)
    deploy/measure/handshake.py 20              (from the repository root)

Logs and kits go to /dev/shm. Prints min and median wall times in ms.
"""
import os, socket, statistics, subprocess, sys, time

BIN = "target/release"
HS = "deploy/measure/floor/target/release/handshake"
TMP = "/dev/shm/teleop-handshake"
TELEOP = f"{BIN}/teleop"


def free_port():
    s = socket.socket()
    s.bind(("127.0.0.1", 0))
    p = s.getsockname()[1]
    s.close()
    return p


def kit(r):
    d = f"{TMP}/kit{r}"
    subprocess.run(["rm", "-rf", d], check=True)
    subprocess.run([TELEOP, "creds", "--out", d, "--run-id", f"hs{r}", "--endpoint",
                    f"tcp/127.0.0.1:{free_port()}"], check=True, stdout=subprocess.DEVNULL)
    return d


def timed(procs):
    t0 = time.perf_counter()
    ps = [subprocess.Popen(a, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL) for a in procs]
    codes = [p.wait() for p in ps]
    assert all(c == 0 for c in codes), codes
    return (time.perf_counter() - t0) * 1000


def floor(r):
    d = kit(r)
    return timed([[HS, who, f"{d}/{who}.json5", f"hs{r}"] for who in ("emulator", "master", "slave")])


def by_hand(r, ten_ticks):
    d = kit(r)
    procs = []
    for who, prog in (("emulator", "teleop-channel-emulator"), ("master", "teleop-master"),
                      ("slave", "teleop-slave")):
        a = [f"{BIN}/{prog}", "--zenoh-config", f"{d}/{who}.json5", "--run-id", f"hs{r}",
             "--clock", "sim", "--out", f"{TMP}/hand{r}"]
        procs.append(a + (["--set", "duration_s=0.01"] if ten_ticks else []))
    return timed(procs)


def command(a):
    return timed([[TELEOP] + a])


def main():
    n = int(sys.argv[1]) if len(sys.argv) > 1 else 20
    os.makedirs(TMP, exist_ok=True)
    cases = {
        "bare three-process handshake": lambda r: floor(r),
        "teleop processes by hand, 10 ticks": lambda r: by_hand(r, True),
        "teleop up --clock sim, 10 ticks": lambda r: command(
            ["up", "--clock", "sim", "--quiet", "--out", f"{TMP}/up", "--set", "duration_s=0.01"]),
        "teleop sim, 10 s": lambda r: command(["sim", "--quiet", "--out", f"{TMP}/sim"]),
        "teleop processes by hand, 10 s": lambda r: by_hand(r, False),
        "teleop up --clock sim, 10 s": lambda r: command(
            ["up", "--clock", "sim", "--quiet", "--out", f"{TMP}/up"]),
    }
    got = {k: [] for k in cases}
    for i in range(n + 1):
        for j, (k, f) in enumerate(cases.items()):
            ms = f(i * len(cases) + j)
            if i > 0:
                got[k].append(ms)
    for k, v in got.items():
        print(f"{k:36s} min {min(v):6.1f} ms, median {statistics.median(v):6.1f} ms")
    subprocess.run(["rm", "-rf", TMP], check=True)


if __name__ == "__main__":
    main()
