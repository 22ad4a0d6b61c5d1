// A minimal Foxglove WebSocket (v1) client for the page: subscribes to every advertised channel
// (but those switched off with setWanted), decodes JSON message data, reconnects with back-off
// when the server goes away.
export class FoxgloveStream {
  constructor(url, { onMessage, onState, unwanted = [] }) {
    this.unwanted = new Set(unwanted); // topics not subscribed
    this.url = url;
    this.onMessage = onMessage;
    this.onState = onState;
    this.channels = new Map(); // channel id -> channel
    this.subs = new Map(); // subscription id -> channel
    this.nextSub = 1;
    this.delay = 500;
    this.closed = false;
    this.bytes = 0;
    this.handleMs = 0; // total time spent in message handling
    this.connect();
  }

  connect() {
    if (this.closed) return;
    const ws = new WebSocket(this.url, ["foxglove.websocket.v1"]);
    ws.binaryType = "arraybuffer";
    this.ws = ws;
    ws.onopen = () => {
      this.delay = 500;
      this.channels.clear();
      this.subs.clear();
      this.onState("open");
    };
    ws.onclose = () => {
      this.onState("closed");
      if (this.closed) return;
      setTimeout(() => this.connect(), this.delay);
      this.delay = Math.min(this.delay * 2, 4000);
    };
    ws.onerror = () => {}; // onclose follows
    ws.onmessage = (ev) => {
      const t0 = performance.now();
      this.handle(ev.data);
      this.handleMs += performance.now() - t0;
    };
  }

  subscribe(channels) {
    const subscriptions = [];
    for (const ch of channels) {
      const id = this.nextSub++;
      this.subs.set(id, ch);
      subscriptions.push({ id, channelId: ch.id });
    }
    if (subscriptions.length && this.ws.readyState === WebSocket.OPEN) this.ws.send(JSON.stringify({ op: "subscribe", subscriptions }));
  }

  // Subscribes to a topic again, or unsubscribes from it (the server then sends nothing of it).
  setWanted(topic, on) {
    if (on) this.unwanted.delete(topic); else this.unwanted.add(topic);
    if (!this.ws || this.ws.readyState !== WebSocket.OPEN) return;
    if (on) {
      const have = new Set([...this.subs.values()].map((ch) => ch.topic));
      this.subscribe([...this.channels.values()].filter((ch) => ch.topic === topic && !have.has(topic)));
    } else {
      const ids = [...this.subs].filter(([, ch]) => ch.topic === topic).map(([id]) => id);
      for (const id of ids) this.subs.delete(id);
      if (ids.length) this.ws.send(JSON.stringify({ op: "unsubscribe", subscriptionIds: ids }));
    }
  }

  handle(data) {
    if (typeof data === "string") {
      const msg = JSON.parse(data);
      if (msg.op === "serverInfo") {
        this.server = msg;
        this.onState("serverInfo", msg);
      } else if (msg.op === "advertise") {
        for (const ch of msg.channels) this.channels.set(ch.id, ch);
        this.subscribe(msg.channels.filter((ch) => !this.unwanted.has(ch.topic)));
      } else if (msg.op === "unadvertise") {
        for (const id of msg.channelIds) this.channels.delete(id);
        for (const [sid, ch] of this.subs) if (msg.channelIds.includes(ch.id)) this.subs.delete(sid);
      } else if (msg.op === "status") {
        this.onState("status", msg);
      }
      return;
    }
    const view = new DataView(data);
    this.bytes += data.byteLength;
    if (view.byteLength < 13 || view.getUint8(0) !== 0x01) return;
    const ch = this.subs.get(view.getUint32(1, true));
    if (!ch) return;
    const t = Number(view.getBigUint64(5, true)) * 1e-9;
    const text = new TextDecoder().decode(new Uint8Array(data, 13));
    this.onMessage(ch.topic, t, JSON.parse(text));
  }
}
