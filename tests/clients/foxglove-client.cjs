// A Foxglove WebSocket client made with the protocol's own client library
// (@foxglove/ws-protocol, over the `ws` package), as the Foxglove app subscribes: every
// advertised channel. Counts messages per topic until the server closes (the view ends
// after the run) or SECONDS pass, and, with SET (`name=value`), reads the parameters once
// the first /sync message came, sets that one, and reads the answer.
//
//   node foxglove-client.cjs NODE_MODULES URL_FILE SECONDS [name=value]
//
// URL_FILE holds the view's URL, token included (`teleop up --view` writes OUT/view.url):
// the token is a secret, so it is not on this command line.
//
// Prints one JSON object on stdout: {"counts": {topic: n}, "first_ms": {topic: t},
// "last_ms": {topic: t}, "schemas": {topic: "encoding/schemaName"}, "before": [...],
// "after": [...], "statuses": [...], "closed": bool}
const path = require("path");
const [modules, urlFile, seconds, set] = process.argv.slice(2);
const url = require("fs").readFileSync(urlFile, "utf8").trim();
const { FoxgloveClient } = require(path.join(modules, "@foxglove/ws-protocol"));
const WebSocket = require(path.join(modules, "ws"));

const started = Date.now();
const out = { counts: {}, first_ms: {}, last_ms: {}, schemas: {}, before: null, after: null, statuses: [], closed: false };
const topics = new Map();
// foxglove.sdk.v1 is the protocol foxglove.websocket.v1 renamed; the library speaks both.
const ws = new WebSocket(url, ["foxglove.sdk.v1", FoxgloveClient.SUPPORTED_SUBPROTOCOL]);
const client = new FoxgloveClient({ ws });
let asked = false;

function finish() {
  process.stdout.write(JSON.stringify(out) + "\n");
  process.exit(0);
}

client.on("advertise", (channels) => {
  for (const ch of channels) {
    const sub = client.subscribe(ch.id);
    topics.set(sub, ch.topic);
    out.schemas[ch.topic] = `${ch.encoding}/${ch.schemaName}`;
  }
});
client.on("message", ({ subscriptionId, data }) => {
  const topic = topics.get(subscriptionId);
  if (topic === undefined) return;
  const t = Date.now() - started;
  out.counts[topic] = (out.counts[topic] ?? 0) + 1;
  if (out.first_ms[topic] === undefined) out.first_ms[topic] = t;
  out.last_ms[topic] = t;
  if (set && !asked && topic === "/sync") {
    asked = true;
    client.getParameters([], "before");
  }
});
client.on("parameterValues", ({ parameters, id }) => {
  if (id === "before") {
    out.before = parameters;
    const [name, value] = set.split("=");
    client.setParameters([{ name, value: Number(value), type: "float64" }], "after");
  } else if (id === "after") {
    out.after = parameters;
  }
});
client.on("status", (s) => out.statuses.push(s.message));
client.on("error", (e) => out.statuses.push(`error: ${e && e.message}`));
client.on("close", () => {
  out.closed = true;
  finish();
});
setTimeout(finish, Number(seconds) * 1000);
