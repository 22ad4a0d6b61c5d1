// The overstep dashboard: one Foxglove WebSocket stream (the page's own server) feeds the 3D view,
// the plots and the status; commands go to POST /api/... with the token the user unlocked once.
import { FoxgloveStream } from "./foxglove.js";
import { SceneView } from "./scene.js";
import { LivePlot } from "./plots.js";

const $ = (id) => document.getElementById(id);
const view = new SceneView($("scene"));
window.overstep = { view, stats: { messages: 0, byTopic: {} } };

const plotsEl = $("plots");
const plots = {
  cost: new LivePlot(plotsEl, "L_y and cost terms c_i L_i", "-"),
  distance: new LivePlot(plotsEl, "Min distances and joint-limit margin", "m, rad"),
  cycle: new LivePlot(plotsEl, "Control cycle time and jitter", "ms"),
  missed: new LivePlot(plotsEl, "Missed control cycles per 100 ms", "cycles"),
  planning: new LivePlot(plotsEl, "Footstep planning time vs budget", "ms"),
};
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
  switch (topic) {
    case "/robot/collision_model":
    case "/robot/balance":
    case "/scene/obstacles":
    case "/scene/step_surfaces":
    case "/plan/footsteps":
      view.sceneUpdate(topic, msg);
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
  $("daemon").textContent = `overstepd ${st.daemon}`;
  const rows = [];
  rows.push(["E-stop", st.estop ? '<span class="estop-on">LATCHED</span>' : "released"]);
  if (st.walking) {
    rows.push(["Walking", st.walking.enabled ? "on" : "stopped (after the current leg)"]);
    rows.push(["Leg / phase", `${st.walking.leg} / ${st.walking.phase}`]);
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

setInterval(() => { for (const p of Object.values(plots)) p.draw(); }, 100);

// ---- live or replay -------------------------------------------------------------------------------
{
  const url = `${location.protocol === "https:" ? "wss" : "ws"}://${location.host}/`;
  window.overstep.stream = new FoxgloveStream(url, {
    onMessage,
    onState: (what, msg) => {
      if (what === "open") setConn("live", true);
      else if (what === "closed") setConn("disconnected, reconnecting…", false);
      else if (what === "serverInfo") setConn(`live: ${msg.name}`, true);
    },
  });
}

// ---- view controls --------------------------------------------------------------------------------
for (const r of document.querySelectorAll('input[name="cam"]')) r.addEventListener("change", () => view.setFollow(r.value === "follow" && r.checked));
$("show-obstacles").addEventListener("change", (e) => view.setVisible("/scene/obstacles", e.target.checked));
$("show-surfaces").addEventListener("change", (e) => view.setVisible("/scene/step_surfaces", e.target.checked));
$("show-plan").addEventListener("change", (e) => view.setVisible("/plan/footsteps", e.target.checked));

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
if (token) tryUnlock(token); else unlocked(false);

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
