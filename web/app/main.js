// The overstep dashboard: one Foxglove WebSocket stream (the page's own server) feeds the 3D view,
// the plots and the status; commands go to POST /api/... with the token the user unlocked once.
// Replay mode (/?replay=NAME, or a local .mcap file): a recording on a timeline through the same
// message handler.
import { FoxgloveStream } from "./foxglove.js";
import { SceneView } from "./scene.js";
import { LivePlot } from "./plots.js";
import { readMcap, Replay } from "./replay.js";

const $ = (id) => document.getElementById(id);
const view = new SceneView($("scene"));
window.overstep = { view, stats: { messages: 0, byTopic: {} } };

const plotsEl = $("plots");
const plots = {
  cost: new LivePlot(plotsEl, "L_y and cost terms c_i L_i", "-"),
  distance: new LivePlot(plotsEl, "Min distances and joint-limit margin", "m, rad"),
  cycle: new LivePlot(plotsEl, "Control cycle time and jitter", "ms"),
  missed: new LivePlot(plotsEl, "Missed control cycles per 100 ms", "cycles"),
  planning: new LivePlot(plotsEl, "Footstep planning time vs budget (per leg)", "ms"),
  stepCost: new LivePlot(plotsEl, "Integrated cost per step: executed, predicted before / after re-initialisation", "∫L dt", 30, { x: "step", points: true, relative: false }),
  stepTime: new LivePlot(plotsEl, "Kinematic evaluation time vs each step's budget", "ms", 30, { x: "step", points: true, relative: false }),
};
let stepSeq = 0; // steps seen (x of the per-step plots)
let footsteps = null; // the latest /plan/footsteps metadata
window.overstep.plots = plots;

let token = localStorage.getItem("overstep.token") || "";
let lastStatus = null;

function setConn(text, ok) {
  const c = $("conn");
  c.textContent = text;
  c.classList.toggle("off", !ok);
}

const ms = (v) => (typeof v === "number" ? v * 1e3 : null);

function onMessage(topic, t, msg) {
  const s = window.overstep.stats;
  s.messages++;
  s.byTopic[topic] = (s.byTopic[topic] || 0) + 1;
  s.lastT = t; // log time of the newest message handled (s since the epoch): the page's lag
  switch (topic) {
    case "/plan/footsteps":
      footsteps = Object.fromEntries((msg.entities[0]?.metadata || []).map((m) => [m.key, m.value]));
      view.sceneUpdate(topic, msg);
      break;
    case "/robot/collision_model":
    case "/robot/balance":
    case "/scene/obstacles":
    case "/scene/step_surfaces":
    case "/perception/obstacles":
    case "/perception/step_surfaces":
    case "/perception/camera":
      view.sceneUpdate(topic, msg);
      break;
    case "/perception/depth":
      view.pointCloud(topic, msg);
      break;
    case "/overstep/steps":
      stepSeq++;
      plots.stepCost.push(stepSeq, { executed: msg.cost, "predicted (planned)": msg.predicted_planned, "predicted (run)": msg.predicted_run });
      plots.stepTime.push(stepSeq, { evaluation: ms(msg.evaluation_time), budget: ms(msg.evaluation_budget) });
      break;
    case "/tf":
      view.frameTransform(msg);
      break;
    case "/overstep/costs":
      plots.cost.push(t, { L_y: msg.L_y, ...msg.terms });
      plots.distance.push(t, { self: msg.min_self_distance, obstacle: msg.min_obstacle_distance, "joint margin": msg.joint_limit_margin });
      break;
    case "/overstep/timing":
      plots.cycle.push(t, { "cycle mean": ms(msg.cycle_time.mean), "cycle p99": ms(msg.cycle_time.p99), "cycle max": ms(msg.cycle_time.max), "jitter p99": ms(msg.period_jitter.p99) });
      plots.missed.push(t, { missed: msg.missed_cycles, overruns: msg.overruns });
      plots.planning.push(t, { planning: ms(msg.planning_time), budget: ms(msg.planning_budget) });
      break;
    case "/overstep/status":
      showStatus(msg);
      break;
  }
}

function showStatus(st) {
  lastStatus = st;
  // How far behind the stream the page is (a slow machine or link): said next to "live".
  const lag = Date.now() / 1000 - (st.timestamp ? st.timestamp.sec + st.timestamp.nsec * 1e-9 : Date.now() / 1000);
  if (window.overstep.stream && !window.overstep.replay) {
    const c = $("conn");
    const base = c.textContent.replace(/ \(.* behind\)$/, "");
    if (base.startsWith("live")) c.textContent = lag > 2 ? `${base} (${lag.toFixed(0)} s behind)` : base;
  }
  $("daemon").textContent = `overstepd ${st.daemon}`;
  const rows = [];
  rows.push(["E-stop", st.estop ? '<span class="estop-on">LATCHED</span>' : "released"]);
  if (st.walking) {
    rows.push(["Walking", st.walking.enabled ? "on" : "stopped (after the current leg)"]);
    rows.push(["Leg / phase", `${st.walking.leg} / ${st.walking.phase}`]);
    if (footsteps) rows.push(["Step (of the leg)", `${footsteps.current_step} of ${footsteps.steps}`]);
    rows.push(["Steps completed", st.walking.steps_completed]);
    rows.push(["Control cycles", st.walking.cycles]);
  }
  for (const s of st.stages) rows.push([`stage ${s.name}`, `${s.state}${s.ready ? "" : " (not ready)"} ${s.status || ""} ${s.error || ""}`]);
  const table = document.createElement("table");
  for (const [k, v] of rows) {
    const tr = table.insertRow();
    tr.insertCell().textContent = k;
    const td = tr.insertCell();
    if (typeof v === "string" && v.startsWith("<span")) td.innerHTML = v; else td.textContent = String(v);
  }
  $("status").replaceChildren(table);
  const pre = document.createElement("pre");
  pre.textContent = (st.warnings || []).map((w) => w.trimEnd()).join("\n");
  $("warnings").replaceChildren(pre);
  $("walk").textContent = st.walking && !st.walking.enabled ? "Start walking" : "Stop walking";
}

// Plots redraw at most 10 times a second, and leave the page at least twice their drawing time for
// everything else (software rendering on a loaded machine must not starve the stream).
window.overstep.plotMs = 0;
{
  let cost = 0;
  const redraw = () => {
    const t0 = performance.now();
    for (const p of Object.values(plots)) p.draw();
    const dt = performance.now() - t0;
    window.overstep.plotMs += dt;
    cost = 0.7 * cost + 0.3 * dt;
    setTimeout(redraw, Math.max(100, 3 * cost));
  };
  setTimeout(redraw, 100);
}

// ---- live or replay -------------------------------------------------------------------------------
const params = new URLSearchParams(location.search);
const replayName = params.get("replay");
const fmt = (t) => t.toFixed(1);

function resetAll() {
  view.clear();
  for (const p of Object.values(plots)) p.reset();
  stepSeq = 0;
  footsteps = null;
}

function startReplay(bytes, name) {
  if (window.overstep.stream) {
    window.overstep.stream.closed = true;
    window.overstep.stream.ws.close();
  }
  const rec = readMcap(new Uint8Array(bytes));
  $("replay").hidden = false;
  $("replay-pick").hidden = true;
  $("token-box").hidden = true;
  for (const id of ["estop", "reset", "walk", "goal"]) $(id).hidden = true;
  $("live-link").hidden = false;
  setConn(`replay: ${name} (${rec.messages.length} messages${rec.complete ? "" : ", still being recorded"})`, true);
  const timeline = $("timeline");
  const replay = new Replay(rec, {
    deliver: onMessage,
    clear: resetAll,
    onTime: (t, t0, t1) => {
      if (!timeline.matches(":active")) timeline.value = String(t1 > t0 ? Math.round(((t - t0) / (t1 - t0)) * 1000) : 0);
      $("replay-time").textContent = `${fmt(t - t0)} / ${fmt(t1 - t0)} s`;
      $("play").textContent = replay.playing ? "Pause" : "Play";
    },
  });
  window.overstep.replay = replay;
  timeline.addEventListener("input", () => replay.seek(replay.t0 + (Number(timeline.value) / 1000) * (replay.t1 - replay.t0)));
  $("play").addEventListener("click", () => { if (replay.playing) replay.pause(); else replay.play(); replay.onTime(replay.t, replay.t0, replay.t1); });
  $("speed").addEventListener("change", (e) => { replay.speed = Number(e.target.value); });
  replay.seek(replay.t0);
  replay.play();
}

if (replayName) {
  setConn(`loading ${replayName}…`, false);
  fetch(`/api/recording?name=${encodeURIComponent(replayName)}`).then(async (r) => {
    if (!r.ok) throw new Error((await r.json().catch(() => ({}))).error || `HTTP ${r.status}`);
    startReplay(await r.arrayBuffer(), replayName);
  }).catch((e) => {
    setConn(`replay of ${replayName} failed: ${e.message}`, false);
    $("live-link").hidden = false;
  });
} else {
  const url = `${location.protocol === "https:" ? "wss" : "ws"}://${location.host}/`;
  window.overstep.stream = new FoxgloveStream(url, {
    onMessage,
    unwanted: $("show-cloud").checked ? [] : ["/perception/depth"],
    onState: (what, msg) => {
      if (what === "open") setConn("live", true);
      else if (what === "closed") setConn("disconnected, reconnecting…", false);
      else if (what === "serverInfo") setConn(`live: ${msg.name}`, true);
    },
  });
  fetch("/api/recordings").then((r) => r.json()).then((j) => {
    for (const rec of j.recordings || []) {
      const o = document.createElement("option");
      o.value = rec.name;
      o.textContent = `${rec.name} (${(rec.size / 1048576).toFixed(1)} MiB${rec.recording_now ? ", recording" : ""})`;
      $("recordings").append(o);
    }
  }).catch(() => {});
}
$("recordings").addEventListener("change", (e) => { if (e.target.value) location.search = `?replay=${encodeURIComponent(e.target.value)}`; });
$("mcap-file").addEventListener("change", async (e) => {
  const f = e.target.files[0];
  if (f) startReplay(await f.arrayBuffer(), f.name);
});

// ---- view controls --------------------------------------------------------------------------------
for (const r of document.querySelectorAll('input[name="cam"]')) r.addEventListener("change", () => view.setFollow(r.value === "follow" && r.checked));
$("show-obstacles").addEventListener("change", (e) => view.setVisible("/scene/obstacles", e.target.checked));
$("show-surfaces").addEventListener("change", (e) => view.setVisible("/scene/step_surfaces", e.target.checked));
$("show-plan").addEventListener("change", (e) => view.setVisible("/plan/footsteps", e.target.checked));
$("show-pobstacles").addEventListener("change", (e) => view.setVisible("/perception/obstacles", e.target.checked));
$("show-psurfaces").addEventListener("change", (e) => view.setVisible("/perception/step_surfaces", e.target.checked));
$("show-camera").addEventListener("change", (e) => view.setVisible("/perception/camera", e.target.checked));
$("show-cloud").addEventListener("change", (e) => {
  view.setVisible("/perception/depth", e.target.checked);
  // Live: the server stops sending the cloud (the largest message) while it is hidden.
  if (window.overstep.stream) window.overstep.stream.setWanted("/perception/depth", e.target.checked);
});

// ---- commands -------------------------------------------------------------------------------------
async function command(what, body) {
  const r = await fetch(`/api/${what}`, {
    method: "POST",
    headers: { Authorization: `Bearer ${token}`, "Content-Type": "application/json" },
    body: JSON.stringify(body || {}),
  });
  const j = await r.json().catch(() => ({ ok: false, error: `HTTP ${r.status}` }));
  if (r.status === 401) lock();
  return j;
}

function unlocked(on) {
  for (const id of ["estop", "reset", "walk", "goal"]) $(id).disabled = !on;
  $("token-box").hidden = on;
}
function lock() {
  token = "";
  localStorage.removeItem("overstep.token");
  unlocked(false);
}

async function tryUnlock(candidate) {
  token = candidate;
  const j = await command("auth");
  if (j.ok) {
    localStorage.setItem("overstep.token", token);
    unlocked(true);
  } else {
    lock();
    $("token").placeholder = "wrong token";
  }
}
$("unlock").addEventListener("click", () => tryUnlock($("token").value.trim()));
$("token").addEventListener("keydown", (e) => { if (e.key === "Enter") tryUnlock($("token").value.trim()); });
if (replayName) unlocked(false); else if (token) tryUnlock(token); else unlocked(false);

$("estop").addEventListener("click", () => command("estop"));
$("reset").addEventListener("click", async () => {
  const j = await command("reset");
  if (j.result && j.result !== "ok") $("reset").title = `last reset: ${j.result}`;
});
$("walk").addEventListener("click", () => command("walk", { walking: !(lastStatus && lastStatus.walking && lastStatus.walking.enabled) }));
let picking = false;
$("goal").addEventListener("click", () => { picking = !picking; $("goal").classList.toggle("active", picking); });
$("scene").addEventListener("click", (ev) => {
  if (!picking) return;
  const p = view.floorPoint(ev);
  if (!p) return;
  picking = false;
  $("goal").classList.remove("active");
  const yaw = view.base ? Math.atan2(p.y - view.base.y, p.x - view.base.x) : 0;
  command("goal", { x: p.x, y: p.y, yaw });
});
