#!/usr/bin/env python3
"""The held message through an ACL router (docs/distributed.md), looked for in Python: not
reproduced (0 holds in about 500,000 round trips over TCP, 0 in 60,000 over mutual TLS on
the low-latency transport, Dec 2026; its cause, found with teleop's own processes, is
zenoh-link-tls's stream race: docs/upstream/zenoh-link-tls.md). Run with the tests' clients:
  target/py-clients/bin/python tests/clients/held-message.py --acl project --n 20000

Minimal reproducer: strict ping-pong between zenoh clients through a zenoh router
(a Python session in router mode), with or without an access-control list on the router.

  python repro.py --acl none|allow|allowrule|project --n 20000 --attempts K [options]

--tls DIR: mutual TLS with the certificates of `teleop certs --router --out DIR`;
--lowlatency 1: every session on the low-latency transport.

Topologies (--topo):
  pair: driver A (identity "master") puts on teleop/x/state/master; echo B (identity
        "emulator") answers each sample on teleop/x/inbox/master.
  hub:  driver (identity "emulator") puts on teleop/x/inbox/master and .../inbox/slave;
        echo "master" answers on teleop/x/state/master, echo "slave" on .../state/slave;
        the driver waits for both answers before the next round (like one lockstep tick).
--observer adds an idle client ("observer") subscribed to teleop/*/** (it only counts).

A round that takes > --hold-ms (100 ms) is a "hold". The driver keeps waiting up to
--stuck-s (2 s) for the missing answer(s); then resends (same seq) to the peers still
missing and records what came back. Timestamps from both ends (CLOCK_MONOTONIC, shared by
all processes of the host) tell which leg was slow (driver->router->echo or back).

ACLs: none; allow (enabled, default allow, no rules: NB in zenoh 1.10.2 this installs no
interceptor on any face); allowrule (default deny + one rule allowing every message on **
for every subject, ingress+egress, so both interceptors run on every message); project
(deploy/zenoh/router-tls.json5's rules for master/slave/emulator/observer, subjects by zid,
or by username with --auth usrpwd).
"""
import argparse
import json
import tempfile
import os
import queue
import random
import signal
import socket
import struct
import subprocess
import sys
import threading
import time

import faulthandler

import zenoh

_STACKF = sys.stderr  # SIGUSR1 dumps every thread's stack here
faulthandler.register(signal.SIGUSR1, file=_STACKF, all_threads=True)

IDS = {  # identity -> zid
    "master": "a1a1a1a1a1a1a1a1",
    "slave": "b2b2b2b2b2b2b2b2",
    "emulator": "e5e5e5e5e5e5e5e5",
    "observer": "c3c3c3c3c3c3c3c3",
}
ALL_MSGS = ["put", "delete", "declare_subscriber", "query", "reply", "declare_queryable",
            "liveliness_token", "liveliness_query", "declare_liveliness_subscriber"]

# payload header: seq (q), t_send_driver (d), t_recv_echo (d), t_send_echo (d)
HDR = struct.Struct("<qddd")


def topo_roles(topo):
    """(driver identity, [(echo identity, key driver->echo, key echo->driver)])"""
    if topo == "pair":
        return "master", [("emulator", "teleop/x/state/master", "teleop/x/inbox/master")]
    return "emulator", [("master", "teleop/x/inbox/master", "teleop/x/state/master"),
                        ("slave", "teleop/x/inbox/slave", "teleop/x/state/slave")]


def project_rules(flows):
    def r(id_, flow, keys, msgs):
        return {"id": id_, "flows": [flow], "key_exprs": keys, "messages": msgs,
                "permission": "allow"}
    rules = []
    for me in ("master", "slave"):
        rules += [
            r(f"{me}-0", "ingress", [f"teleop/*/state/{me}", f"teleop/*/log/{me}"], ["put"]),
            r(f"{me}-1", "ingress", [f"teleop/*/inbox/{me}", "teleop/*/control"], ["declare_subscriber"]),
            r(f"{me}-6", "egress", ["teleop/*/**"], ALL_MSGS),
        ]
    rules += [
        r("emulator-0", "ingress", ["teleop/*/inbox/master", "teleop/*/inbox/slave",
                                    "teleop/*/control", "teleop/*/channel/stats"], ["put"]),
        r("emulator-1", "ingress", ["teleop/*/state/master", "teleop/*/state/slave"], ["declare_subscriber"]),
        r("emulator-6", "egress", ["teleop/*/**"], ALL_MSGS),
        r("observer-0", "ingress", ["teleop/*/**"], ["declare_subscriber"]),
        r("observer-3", "egress", ["teleop/*/**"], ALL_MSGS),
    ]
    return [x for x in rules if x["flows"][0] in flows]


def acl_config(args):
    kind, fl = args.acl, args.flows.split(",")
    if kind == "none":
        return None
    if kind == "allow":
        return {"enabled": True, "default_permission": "allow",
                "rules": [], "subjects": [], "policies": []}
    if kind == "allowrule":
        return {"enabled": True, "default_permission": "deny",
                "rules": [{"id": "all", "flows": fl, "messages": ALL_MSGS,
                           "key_exprs": ["**"], "permission": "allow"}],
                "subjects": [{"id": "any"}],
                "policies": [{"id": "p", "rules": ["all"], "subjects": ["any"]}]}
    if kind == "project":
        rules = project_rules(fl)
        if args.auth == "usrpwd":
            subjects = [{"id": w, "usernames": [w]} for w in IDS]
        else:
            subjects = [{"id": w, "zids": [z]} for w, z in IDS.items()]
        pol = []
        for w in IDS:
            rs = sorted(x["id"] for x in rules if x["id"].startswith(w + "-"))
            if rs:
                pol.append({"id": w, "rules": rs, "subjects": [w]})
        # with only one flow given, the other flow is left open (default allow)
        return {"enabled": True, "default_permission": "deny" if len(fl) == 2 else "allow",
                "rules": rules, "subjects": subjects, "policies": pol}
    raise ValueError(kind)


def base_config(args, mode, who=None):
    c = zenoh.Config()
    c.insert_json5("mode", json.dumps(mode))
    c.insert_json5("scouting/multicast/enabled", "false")
    c.insert_json5("scouting/gossip/autoconnect", "[]")
    if args.rtq:
        c.insert_json5("transport/link/tx/queue/size/real_time", str(args.rtq))
    if who:
        c.insert_json5("id", json.dumps(IDS[who]))
    if args.auth == "usrpwd":
        if mode == "router":
            c.insert_json5("transport/auth/usrpwd/dictionary_file", json.dumps(args.dict_file))
        else:
            c.insert_json5("transport/auth/usrpwd/user", json.dumps(who))
            c.insert_json5("transport/auth/usrpwd/password", json.dumps("pw-" + who))
    if args.lowlatency:
        c.insert_json5("transport/unicast/lowlatency", "true")
        c.insert_json5("transport/unicast/qos/enabled", "false")
    proto = "tls" if args.tls else "tcp"
    if args.tls:
        # `teleop certs --router --out DIR`: ca.pem, <identity>.pem and <identity>-key.pem
        me = "router" if mode == "router" else who
        d = args.tls
        tls = {"root_ca_certificate": f"{d}/ca.pem", "enable_mtls": True,
               "verify_name_on_connect": True}
        if mode == "router":
            tls.update(listen_certificate=f"{d}/{me}.pem", listen_private_key=f"{d}/{me}-key.pem")
        else:
            tls.update(connect_certificate=f"{d}/{me}.pem", connect_private_key=f"{d}/{me}-key.pem")
        c.insert_json5("transport/link/tls", json.dumps(tls))
    ep = json.dumps([f"{proto}/127.0.0.1:{args.port}"])
    if mode == "router":
        c.insert_json5("listen/endpoints", ep)
        c.insert_json5("connect/endpoints", "[]")
        c.insert_json5("adminspace/permissions", '{"read": false, "write": false}')
        acl = acl_config(args)
        if acl is not None:
            c.insert_json5("access_control", json.dumps(acl))
    else:
        c.insert_json5("listen/endpoints", "[]")
        c.insert_json5("connect/endpoints", ep)
    return c


def qos(args):
    cc = {"block": zenoh.CongestionControl.BLOCK, "drop": zenoh.CongestionControl.DROP}[args.cc]
    pr = {"rt": zenoh.Priority.REAL_TIME, "ia": zenoh.Priority.INTERACTIVE_HIGH,
          "data": zenoh.Priority.DATA}[args.prio]
    return dict(congestion_control=cc, priority=pr, express=bool(args.express))


def wait_forever():
    ev = threading.Event()
    signal.signal(signal.SIGTERM, lambda *a: ev.set())
    try:
        while not ev.wait(1.0):
            pass
    except KeyboardInterrupt:
        pass


def role_router(args):
    s = zenoh.open(base_config(args, "router"))
    print("READY", s.info.zid(), flush=True)
    wait_forever()
    s.close()


def role_echo(args):
    who = args.who
    _, echos = topo_roles(args.topo)
    k_in, k_out = [(a, b) for (w, a, b) in echos if w == who][0]
    s = zenoh.open(base_config(args, "client", who))
    pub = s.declare_publisher(k_out, **qos(args))
    stats = {"recv": 0, "dups": 0}
    seen = set()
    pad = b"\0" * max(0, args.reply_size - HDR.size)

    def on_msg(smp):
        t = time.monotonic()
        seq, ta, _, _ = HDR.unpack_from(smp.payload.to_bytes())
        stats["recv"] += 1
        if seq in seen:
            stats["dups"] += 1
        elif args.inject_drop and seq > 0 and seq % args.inject_drop == 0:
            seen.add(seq)
            return  # validation only: swallow the first copy
        seen.add(seq)
        if args.inject and seq > 0 and seq % args.inject == 0:
            time.sleep(0.15)  # validation only: a fake 150 ms hold in the echo
        pub.put(HDR.pack(seq, ta, t, time.monotonic()) + pad)

    sub = s.declare_subscriber(k_in, on_msg)
    print("READY", flush=True)
    wait_forever()
    sys.stderr.write(json.dumps({"echo_" + who: stats}) + "\n")
    s.close()


def role_observer(args):
    s = zenoh.open(base_config(args, "client", "observer"))
    n = [0]

    def cb(smp):
        n[0] += 1
    sub = s.declare_subscriber(args.observer_key, cb)
    print("READY", flush=True)
    wait_forever()
    sys.stderr.write(json.dumps({"observer_recv": n[0]}) + "\n")
    s.close()


def pct(xs, p):
    xs = sorted(xs)
    return xs[min(len(xs) - 1, int(p / 100.0 * len(xs)))]


def role_driver(args):
    deadline = time.monotonic() + args.timeout
    me, echos = topo_roles(args.topo)
    s = zenoh.open(base_config(args, "client", me))
    q = queue.Queue()
    pubs, subs = [], []
    for idx, (w, k_out, k_in) in enumerate(echos):
        def on_reply(smp, idx=idx):
            t = time.monotonic()
            seq, ta, tb_recv, tb_send = HDR.unpack_from(smp.payload.to_bytes())
            q.put((idx, seq, ta, tb_recv, tb_send, t))
        subs.append(s.declare_subscriber(k_in, on_reply))
        pubs.append(s.declare_publisher(k_out, **qos(args)))
    pad = b"\0" * max(0, args.size - HDR.size)
    t0 = time.monotonic()
    while not all(p.matching_status.matching for p in pubs):
        if time.monotonic() - t0 > 10:
            print(json.dumps({"error": "no match"}), flush=True)
            return
        time.sleep(0.01)
    # warm-up: negative seqs until every echo answered one
    w = -1
    got = set(range(len(pubs))) if args.no_warmup else set()
    while time.monotonic() - t0 < 15 and len(got) < len(pubs):
        for p in pubs:
            p.put(HDR.pack(w, time.monotonic(), 0, 0) + pad)
        try:
            while len(got) < len(pubs):
                r = q.get(timeout=0.2)
                if r[1] == w:
                    got.add(r[0])
        except queue.Empty:
            w -= 1
            got = set()
    if len(got) < len(pubs):
        print(json.dumps({"error": "no warm-up reply"}), flush=True)
        return
    if not args.no_warmup:
        time.sleep(0.05)
        while not q.empty():
            q.get_nowait()

    hold_s = args.hold_ms / 1000.0
    lat, holds = [], []
    stuck = lost = late = done = 0
    t_start = time.monotonic()
    for i in range(args.n):
        if time.monotonic() > deadline:
            break
        t_first = time.monotonic()
        pkt = HDR.pack(i, t_first, 0, 0) + pad
        for p in pubs:
            p.put(pkt)
        answers = {}
        sends = 1
        t_win = t_first
        failed = False
        while len(answers) < len(pubs):
            remaining = t_win + args.stuck_s - time.monotonic()
            if remaining <= 0:
                if sends > args.max_resends:
                    lost += 1
                    failed = True
                    break
                if sends == 1:
                    stuck += 1
                sends += 1
                t_win = time.monotonic()
                pkt = HDR.pack(i, t_win, 0, 0) + pad
                for idx, p in enumerate(pubs):
                    if idx not in answers:
                        p.put(pkt)
                continue
            try:
                r = q.get(timeout=remaining)
            except queue.Empty:
                continue
            if r[1] == i and r[0] not in answers:
                answers[r[0]] = r
            else:
                late += 1
        if failed:
            continue
        tr_last = max(a[5] for a in answers.values())
        rtt = tr_last - t_first
        done += 1
        lat.append(rtt)
        if rtt > hold_s or sends > 1:
            h = {"seq": i, "rtt_ms": round(rtt * 1e3, 3), "sends": sends, "legs": []}
            for idx, (_, _, ta, tbr, tbs, tr) in sorted(answers.items()):
                h["legs"].append({"echo": echos[idx][0],
                                  "answered_send_at_ms": round((ta - t_first) * 1e3, 3),
                                  "to_echo_ms": round((tbr - ta) * 1e3, 3),
                                  "echo_proc_ms": round((tbs - tbr) * 1e3, 3),
                                  "back_ms": round((tr - tbs) * 1e3, 3)})
            holds.append(h)
    elapsed = time.monotonic() - t_start
    time.sleep(0.2)
    while not q.empty():
        q.get_nowait()
        late += 1
    res = {"done": done, "n": args.n, "elapsed_s": round(elapsed, 2),
           "holds": len(holds), "stuck": stuck, "lost": lost, "late": late,
           "max_ms": round(max(lat) * 1e3, 3) if lat else None,
           "p50_ms": round(pct(lat, 50) * 1e3, 3) if lat else None,
           "p99_ms": round(pct(lat, 99) * 1e3, 3) if lat else None,
           "p999_ms": round(pct(lat, 99.9) * 1e3, 3) if lat else None,
           "hold_list": holds[:20]}
    print(json.dumps(res), flush=True)
    s.close()


def free_port():
    for _ in range(50):
        p = random.randint(20000, 60000)
        with socket.socket() as so:
            try:
                so.bind(("127.0.0.1", p))
                return p
            except OSError:
                pass
    raise RuntimeError("no port")


PASS = ("acl", "flows", "n", "size", "reply_size", "cc", "prio", "express", "rtq", "port",
        "timeout", "hold_ms", "stuck_s", "max_resends", "observer_key", "auth", "dict_file",
        "topo", "inject", "inject_drop", "no_warmup", "tls", "lowlatency")


def child_args(args, role, who=None):
    a = [sys.executable, os.path.abspath(__file__), role]
    for k in PASS:
        a += ["--" + k.replace("_", "-"), str(getattr(args, k))]
    if who:
        a += ["--who", who]
    return a


def spawn_ready(cmd, env):
    p = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
    line = p.stdout.readline()
    if not line.startswith("READY"):
        raise RuntimeError(f"{cmd[2]} failed: {line!r} {p.stderr.read()[:3000]}")
    return p


def stop(p):
    if p.poll() is None:
        p.send_signal(signal.SIGTERM)
        try:
            p.wait(3)
        except subprocess.TimeoutExpired:
            p.kill()
            p.wait()
    try:
        return p.stderr.read()
    except Exception:
        return ""


def orchestrate(args):
    env = dict(os.environ)
    if args.auth == "usrpwd":
        with open(args.dict_file, "w") as f:
            for u in IDS:
                f.write(f"{u}:pw-{u}\n")
    _, echos = topo_roles(args.topo)
    results = []
    for k in range(args.attempts):
        args.port = free_port()
        procs, info = [], {}
        try:
            procs.append(spawn_ready(child_args(args, "_router"), env))
            time.sleep(0.2)
            for (w, _, _) in echos:
                procs.append(spawn_ready(child_args(args, "_echo", w), env))
            if args.observer:
                procs.append(spawn_ready(child_args(args, "_observer"), env))
            drv = subprocess.Popen(child_args(args, "_driver"), stdout=subprocess.PIPE,
                                   stderr=subprocess.PIPE, text=True, env=env)
            try:
                out, err = drv.communicate(timeout=args.timeout + 30)
            except subprocess.TimeoutExpired:
                drv.kill()
                out, err = drv.communicate()
                out += "\n" + json.dumps({"error": "driver timeout"})
            lines = [l for l in out.splitlines() if l.startswith("{")]
            if len(lines) >= 2 and "error" in json.loads(lines[-1]):
                lines = lines[:-1]  # the result got out, only the exit hung
                info_extra = {"exit_hung": True}
            else:
                info_extra = {}
            info = json.loads(lines[-1]) if lines else {"error": "no output", "stderr": err[-2000:]}
            info.update(info_extra)
        finally:
            for p in reversed(procs):
                for l in (stop(p) or "").splitlines():
                    if l.startswith("{"):
                        try:
                            info.update(json.loads(l))
                        except Exception:
                            pass
        info["attempt"] = k
        results.append(info)
        brief = {x: info.get(x) for x in ("attempt", "done", "elapsed_s", "holds", "stuck",
                                           "lost", "late", "p50_ms", "p99_ms", "p999_ms",
                                           "max_ms", "observer_recv", "error", "exit_hung")}
        brief.update({x: v for x, v in info.items() if x.startswith("echo_")})
        print(json.dumps(brief), flush=True)
        if info.get("hold_list"):
            print("   holds:", json.dumps(info["hold_list"][:8]), flush=True)
    summary = {"SUMMARY": True, **{k: getattr(args, k) for k in
                                   ("topo", "acl", "auth", "flows", "n", "express", "cc", "prio",
                                    "size", "observer")},
               "attempts": len(results),
               "attempts_with_hold": sum(1 for r in results if r.get("holds")),
               "attempts_with_stuck": sum(1 for r in results if r.get("stuck")),
               "total_holds": sum(r.get("holds") or 0 for r in results),
               "errors": sum(1 for r in results if r.get("error")),
               "worst_max_ms": max((r.get("max_ms") or 0) for r in results),
               "worst_p99_ms": max((r.get("p99_ms") or 0) for r in results)}
    print(json.dumps(summary), flush=True)
    if args.log:
        with open(args.log, "a") as f:
            f.write(json.dumps({"argv": sys.argv, "summary": summary, "results": results}) + "\n")


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("role", nargs="?", default="run")
    ap.add_argument("--acl", default="none", choices=["none", "allow", "allowrule", "project"])
    ap.add_argument("--flows", default="ingress,egress")
    ap.add_argument("--topo", default="pair", choices=["pair", "hub"])
    ap.add_argument("--auth", default="none", choices=["none", "usrpwd"])
    ap.add_argument("--dict-file", default=os.path.join(tempfile.gettempdir(), "held-message-users.txt"))
    ap.add_argument("--n", type=int, default=20000)
    ap.add_argument("--attempts", type=int, default=1)
    ap.add_argument("--size", type=int, default=200)
    ap.add_argument("--reply-size", type=int, default=200)
    ap.add_argument("--cc", default="block", choices=["block", "drop"])
    ap.add_argument("--prio", default="rt", choices=["rt", "ia", "data"])
    ap.add_argument("--express", type=int, default=1)
    ap.add_argument("--rtq", type=int, default=16)
    ap.add_argument("--tls", default="", help="mutual TLS with the certificates of `teleop certs --router --out DIR`")
    ap.add_argument("--lowlatency", type=int, default=0, help="1: the low-latency transport on every session")
    ap.add_argument("--observer", action="store_true")
    ap.add_argument("--observer-key", default="teleop/*/**")
    ap.add_argument("--who", default=None)
    ap.add_argument("--no-warmup", type=int, default=0, help="1: first put right after matching (startup race test)")
    ap.add_argument("--inject-drop", type=int, default=0, help="validation: echo ignores the first copy every N seqs")
    ap.add_argument("--inject", type=int, default=0, help="validation: echo sleeps 150 ms every N seqs")
    ap.add_argument("--port", type=int, default=0)
    ap.add_argument("--timeout", type=float, default=60)
    ap.add_argument("--hold-ms", type=float, default=100)
    ap.add_argument("--stuck-s", type=float, default=2.0)
    ap.add_argument("--max-resends", type=int, default=3)
    ap.add_argument("--log", default="", help="append each attempt's result as a JSON line to this file")
    args = ap.parse_args()
    try:
        {"run": orchestrate, "_router": role_router, "_echo": role_echo,
         "_observer": role_observer, "_driver": role_driver}[args.role](args)
    except Exception as e:
        import traceback
        traceback.print_exc()
        print(json.dumps({"error": repr(e)[:300]}), flush=True)
        if args.role != "run":
            os._exit(1)
    if args.role == "_driver":
        os._exit(0)  # don't let a lingering zenoh thread hang the exit


if __name__ == "__main__":
    main()
