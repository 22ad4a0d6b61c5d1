// Starts the real overstepd for the node and browser tests: a config in a temporary folder (a
// free port, the dashboard token, optionally an MCAP file), bounded waits, always stopped.
import { spawn } from "node:child_process";
import { mkdtempSync, writeFileSync, readFileSync, rmSync } from "node:fs";
import { createServer } from "node:net";
import { tmpdir } from "node:os";
import { join, resolve, dirname } from "node:path";
import { fileURLToPath } from "node:url";

export const root = resolve(dirname(fileURLToPath(import.meta.url)), "..", "..");
export const buildDir = process.env.OVERSTEP_BUILD_DIR ? resolve(process.env.OVERSTEP_BUILD_DIR) : join(root, "build");
export const TOKEN = "browser-test-token-0123456789";

export function freePort() {
  return new Promise((ok, fail) => {
    const s = createServer();
    s.on("error", fail);
    s.listen(0, "127.0.0.1", () => {
      const { port } = s.address();
      s.close(() => ok(port));
    });
  });
}

export const sleep = (ms) => new Promise((r) => setTimeout(r, ms));

export async function until(what, fn, timeoutMs = 20000, stepMs = 100) {
  const end = Date.now() + timeoutMs;
  let last;
  while (Date.now() < end) {
    try {
      last = await fn();
      if (last) return last;
    } catch (e) {
      last = e;
    }
    await sleep(stepMs);
  }
  throw new Error(`timed out waiting for ${what} (last: ${last})`);
}

export class Overstepd {
  // mcap: true records to this.mcap (in the daemon's temporary folder, which is also the folder of
  // recordings the page can replay). perception: run the perception stage on the bundled recording
  // (slowly: 2 frames a second).
  // realtime: the control thread SCHED_FIFO as shipped (walking.realtime), where permitted.
  constructor({ port, mcap = false, perception = false, realtime = false, extra = "" } = {}) {
    this.dir = mkdtempSync(join(tmpdir(), "overstep-web-"));
    this.mcap = mcap ? join(this.dir, "recording.mcap") : "";
    this.port = port;
    this.config = join(this.dir, "overstepd.yaml");
    writeFileSync(this.config, [
      "log: {level: info}",
      `http: {address: 127.0.0.1, port: ${port}}`,
      "realtime: {mlockall: false}",
      "systemd: {notify: false, watchdog: false}",
      // The bundled recording (a cluttered course) feeds the perception channels; the robot walks
      // the flat floor on its ground truth (walking.world: scene), so the two do not mix.
      perception ? "perception: {enabled: true, rate: 2, source: recordings/cluttered_course}" : "perception: {enabled: false}",
      `walking: {scene: ${join(root, "config/scenes/flat_floor.yaml")}, world: scene, realtime: ${realtime}, pause: 0.2, stop_timeout: 5}`,
      `dashboard: {token: ${TOKEN}, mcap: "${this.mcap}"}`,
      extra,
    ].join("\n") + "\n");
  }

  async start() {
    this.log = "";
    this.proc = spawn(join(buildDir, "daemon", "overstepd"), ["--config", this.config], { stdio: ["ignore", "pipe", "pipe"] });
    this.proc.stdout.on("data", (d) => { this.log += d; });
    this.proc.stderr.on("data", (d) => { this.log += d; });
    this.exited = new Promise((r) => this.proc.on("exit", (code, sig) => r(code ?? 128)));
    await until("overstepd /readyz", async () => (await fetch(this.url("/readyz"))).status === 200, 60000, 200);
  }

  url(path) { return `http://127.0.0.1:${this.port}${path}`; }

  async metric(name, labels = "") {
    const text = await (await fetch(this.url("/metrics"))).text();
    for (const line of text.split("\n")) {
      if (line.startsWith(name + (labels ? `{${labels}}` : " "))) return Number(line.slice(line.lastIndexOf(" ") + 1));
    }
    return undefined;
  }

  async stop() {
    if (!this.proc || this.proc.exitCode !== null) return this.proc?.exitCode;
    this.proc.kill("SIGTERM");
    const t = setTimeout(() => this.proc.kill("SIGKILL"), 30000);  // walking.stop_timeout is 5 s
    const code = await this.exited;
    clearTimeout(t);
    return code;
  }

  cleanup() { rmSync(this.dir, { recursive: true, force: true }); }
}
