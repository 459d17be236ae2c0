# A plain WebSocket client (the `websockets` package) that holds no credentials and tries
# what an intruder on the machine would: connect to the live view with the Foxglove
# subprotocol and, if let in, set the delay toward the slave to 5 ms.
#
#   python anonymous-view.py URL [URL...]
#
# Prints one JSON object on stdout: for each URL {"url", "refused", "status", "body", "ms"}
# (refused: the handshake was answered with an HTTP error; ms: from the connect to the
# answer) or, if it got in, {"url", "refused": false, "received": [ops], "ms"}.
import asyncio
import json
import sys
import time

from websockets.asyncio.client import connect
from websockets.exceptions import InvalidStatus

SET = {
    "op": "setParameters",
    "id": "intruder",
    "parameters": [{"name": "channel.to_slave.delay_ms", "value": 5.0, "type": "float64"}],
}


async def attempt(url):
    t0 = time.monotonic()
    try:
        async with connect(url, subprotocols=["foxglove.sdk.v1"], open_timeout=10) as ws:
            ms = (time.monotonic() - t0) * 1e3
            received = []
            await ws.send(json.dumps(SET))
            try:
                while len(received) < 50:
                    m = await asyncio.wait_for(ws.recv(), 2)
                    if isinstance(m, str):
                        received.append(json.loads(m).get("op"))
            except (asyncio.TimeoutError, Exception):
                pass
            return {"url": url, "refused": False, "received": received, "ms": ms}
    except InvalidStatus as e:
        r = e.response
        return {
            "url": url,
            "refused": True,
            "status": r.status_code,
            "body": (r.body or b"").decode(errors="replace"),
            "ms": (time.monotonic() - t0) * 1e3,
        }


async def main():
    out = [await attempt(u) for u in sys.argv[1:]]
    print(json.dumps(out))


asyncio.run(main())
