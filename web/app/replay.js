// Replay of an MCAP recording (overstepd's dashboard.mcap, `overstep walk --mcap`) in the page:
// read front to back with @mcap/core's stream reader (a recording still being written is read up
// to its last complete chunk), then played on a timeline through the same message handler as the
// live stream.
import { McapStreamReader } from "@mcap/core";

// Topics whose latest message is the state (drawn); the others are series (plotted; /tf too: it
// carries the robot's base and the camera).
const STATE_TOPICS = new Set(["/robot/collision_model", "/robot/balance", "/scene/obstacles",
  "/scene/step_surfaces", "/plan/footsteps", "/overstep/status", "/perception/obstacles",
  "/perception/step_surfaces", "/perception/camera", "/perception/depth"]);

export function readMcap(bytes) {
  const reader = new McapStreamReader({ validateCrcs: true });
  reader.append(bytes);
  const channels = new Map();
  const messages = [];
  for (let r; (r = reader.nextRecord()); ) {
    if (r.type === "Channel") channels.set(r.id, r);
    else if (r.type === "Message") {
      const ch = channels.get(r.channelId);
      if (ch) messages.push({ topic: ch.topic, t: Number(r.logTime / 1000n) * 1e-6, data: r.data });
    }
  }
  messages.sort((a, b) => a.t - b.t);
  return { channels: [...channels.values()].map((c) => c.topic), messages, complete: reader.done() };
}

export class Replay {
  // deliver(topic, t, msg); clear(): before a seek; onTime(t, t0, t1).
  constructor(recording, { deliver, clear, onTime, span = 20 }) {
    this.messages = recording.messages;
    this.channels = recording.channels;
    this.complete = recording.complete;
    this.deliver = deliver;
    this.clear = clear;
    this.onTime = onTime;
    this.span = span;
    this.t0 = this.messages.length ? this.messages[0].t : 0;
    this.t1 = this.messages.length ? this.messages[this.messages.length - 1].t : 0;
    this.t = this.t0;
    this.next = 0; // index of the first message after this.t
    this.speed = 1;
    this.playing = false;
    this.delivered = 0;
  }

  emit(m) {
    let msg;
    try {
      msg = JSON.parse(new TextDecoder().decode(m.data));
    } catch {
      return;
    }
    this.delivered++;
    this.deliver(m.topic, m.t, msg);
  }

  // First index with time > t.
  indexAfter(t) {
    let lo = 0, hi = this.messages.length;
    while (lo < hi) {
      const mid = (lo + hi) >> 1;
      if (this.messages[mid].t <= t) lo = mid + 1; else hi = mid;
    }
    return lo;
  }

  // Shows the state at t: the latest message of every state topic, the series of the last span.
  seek(t) {
    this.t = Math.min(Math.max(t, this.t0), this.t1);
    this.clear();
    const end = this.indexAfter(this.t);
    const latest = new Map();
    const series = [];
    for (let i = 0; i < end; i++) {
      const m = this.messages[i];
      if (STATE_TOPICS.has(m.topic)) latest.set(m.topic, m);
      else if (m.t >= this.t - this.span || m.topic === "/overstep/steps") series.push(m);
    }
    for (const m of series) this.emit(m);
    for (const m of latest.values()) this.emit(m);
    this.next = end;
    this.onTime(this.t, this.t0, this.t1);
  }

  // Plays forward to t (every message in between, in order).
  advance(t) {
    this.t = Math.min(t, this.t1);
    while (this.next < this.messages.length && this.messages[this.next].t <= this.t) this.emit(this.messages[this.next++]);
    this.onTime(this.t, this.t0, this.t1);
    if (this.t >= this.t1) this.pause();
  }

  play() {
    if (this.playing) return;
    if (this.t >= this.t1) this.seek(this.t0);
    this.playing = true;
    let last = performance.now();
    this.timer = setInterval(() => {
      const now = performance.now();
      this.advance(this.t + ((now - last) / 1000) * this.speed);
      last = now;
    }, 50);
  }

  pause() {
    this.playing = false;
    clearInterval(this.timer);
  }
}
