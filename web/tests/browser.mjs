// The page in headless Debian chromium (playwright-core, no browser download): loads without
// console errors, draws the robot, plots advance, the e-stop latches (checked on /metrics), and
// the page reconnects when overstepd restarts. Screenshots go to docs/images/.
import { copyFileSync, mkdirSync, mkdtempSync, rmSync } from "node:fs";
import { tmpdir } from "node:os";
import { join } from "node:path";
import { chromium } from "playwright-core";

const CHROMIUM = process.env.OVERSTEP_CHROMIUM || "/usr/bin/chromium";
const ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
  "--disable-background-networking", "--disable-component-update", "--disable-sync",
  "--enable-unsafe-swiftshader", "--use-angle=swiftshader"];

// Orange robot pixels (r > g > b) in a box around where the robot's base projects on the canvas.
async function robotPixels(page) {
  return page.evaluate(() => {
    const v = window.overstep.view;
    if (!v.base) return -1;
    const c = v.canvas;
    const p = v.base.clone().project(v.camera);
    const cx = Math.round((p.x + 1) / 2 * c.width), cy = Math.round((1 - p.y) / 2 * c.height);
    const tmp = document.createElement("canvas");
    tmp.width = c.width;
    tmp.height = c.height;
    const g = tmp.getContext("2d");
    g.drawImage(c, 0, 0);
    const half = Math.round(c.height * 0.15);
    const x0 = Math.max(0, cx - half), y0 = Math.max(0, cy - half);
    const img = g.getImageData(x0, y0, Math.min(2 * half, c.width - x0), Math.min(2 * half, c.height - y0)).data;
    let n = 0;
    for (let i = 0; i < img.length; i += 4) if (img[i] > 110 && img[i] > img[i + 1] + 20 && img[i + 1] > img[i + 2] + 10) n++;
    return n;
  });
}

export function browserTests({ Overstepd, freePort, until, sleep, TOKEN, root, test, assert }) {
  test("the dashboard in chromium: robot drawn, plots advance, e-stop latches, reconnects after a restart, replays the recording", async () => {
    const d = new Overstepd({ port: await freePort(), mcap: true, perception: true });
    const profile = mkdtempSync(join(tmpdir(), "overstep-chromium-"));
    let context;
    try {
      await d.start();
      context = await chromium.launchPersistentContext(profile, {
        executablePath: CHROMIUM, headless: true, args: ARGS, viewport: { width: 1100, height: 680 },
      });
      const page = context.pages()[0] || (await context.newPage());
      const problems = [];
      page.on("console", (m) => { if (m.type() === "error") problems.push(m.text()); });
      page.on("pageerror", (e) => problems.push(String(e)));
      const res = await page.goto(d.url("/"));
      assert.equal(res.status(), 200);
      assert.match(res.headers()["content-type"], /^text\/html/);

      // The stream arrives and the robot is drawn where it stands.
      await until("robot on the canvas", async () => (await robotPixels(page)) > 200, 30000, 250);
      // Plots advance.
      const samples = () => page.evaluate(() => window.overstep.plots.cost.samples + window.overstep.plots.cycle.samples);
      const s0 = await samples();
      await until("plots advancing", async () => (await samples()) > s0 + 10, 10000);
      await until("the recording offered for replay", async () => (await page.textContent("#recordings")).includes("recording.mcap"), 10000);
      // Perception draws too (the cloud, the camera), and a walked step lands on the per-step plots.
      await until("depth cloud drawn", () => page.evaluate(() => (window.overstep.view.topics.get("/perception/depth")?.points || 0) > 100), 60000, 250);
      await until("a step's cost plotted", () => page.evaluate(() => window.overstep.plots.stepCost.samples > 0), 120000, 250);
      await sleep(1500);
      mkdirSync(join(root, "docs", "images"), { recursive: true });
      await page.screenshot({ path: join(root, "docs", "images", "dashboard.png") });
      // The plots below the status: timing, the per-step costs and evaluation times.
      await page.evaluate(() => { document.querySelector("aside").scrollTop = 1e6; });
      await sleep(500);
      await page.locator("aside").screenshot({ path: join(root, "docs", "images", "dashboard-plots.png") });
      await page.evaluate(() => { document.querySelector("aside").scrollTop = 0; });

      // Commands need the token: locked until it is given.
      assert.equal(await page.isDisabled("#estop"), true);
      await page.fill("#token", TOKEN);
      await page.click("#unlock");
      await until("commands unlocked", async () => !(await page.isDisabled("#estop")), 5000);
      assert.equal(await d.metric("overstep_control_estop"), 0);
      await page.click("#estop");
      await until("e-stop latched on /metrics", async () => (await d.metric("overstep_control_estop")) === 1, 5000);
      // The page shows it once the stream has caught up (a loaded machine's software renderer lags).
      await until("status shows the e-stop", async () => (await page.textContent("#status")).includes("LATCHED"), 90000, 250);
      await page.screenshot({ path: join(root, "docs", "images", "dashboard-estop.png") });

      assert.deepEqual(problems, [], `console errors: ${problems.join("\n")}`);

      // overstepd restarts: the page reconnects by itself and the stream resumes. While it is
      // down, chromium reports each refused reconnection attempt on the console: expected.
      assert.equal(await d.stop(), 0, d.log);
      await until("page shows the disconnect", async () => (await page.textContent("#conn")).includes("disconnected"), 90000, 250);
      // The restart records anew: keep this run's recording for the replay below.
      copyFileSync(d.mcap, join(d.dir, "first-run.mcap"));
      await d.start();
      const m0 = await page.evaluate(() => window.overstep.stats.messages);
      await until("page live again", async () => (await page.textContent("#conn")).startsWith("live"), 60000, 250);
      await until("messages after the restart", async () => (await page.evaluate(() => window.overstep.stats.messages)) > m0 + 30, 60000, 250);
      await until("robot drawn again", async () => (await robotPixels(page)) > 200, 20000, 250);
      const unexpected = problems.filter((p) => !/WebSocket connection to .* failed|ERR_CONNECTION_REFUSED/.test(p));
      assert.deepEqual(unexpected, [], `console errors: ${unexpected.join("\n")}`);

      // Replay: the page lists the recordings; the first run's plays on a timeline in the same page.
      const listed = await (await fetch(d.url("/api/recordings"))).json();
      assert.ok(listed.recordings.some((r) => r.name === "first-run.mcap"), JSON.stringify(listed));
      problems.length = 0;
      await page.goto(d.url("/?replay=first-run.mcap"));
      await until("recording loaded", () => page.evaluate(() => (window.overstep.replay?.delivered || 0) > 0), 30000, 250);
      assert.match(await page.textContent("#conn"), /^replay: first-run\.mcap/);
      assert.equal(await page.isHidden("#estop"), true, "no commands in replay mode");
      const channels = await page.evaluate(() => window.overstep.replay.channels);
      for (const t of ["/robot/collision_model", "/overstep/costs", "/overstep/steps", "/perception/depth"]) assert.ok(channels.includes(t), t);
      await until("replayed robot on the canvas", async () => (await robotPixels(page)) > 200, 20000, 250);
      const r0 = await samples();
      await until("replayed plots advancing", async () => (await samples()) > r0 + 10, 20000);
      // Seek with the timeline to the middle: the state there is drawn, the plots restart there.
      const mid = await page.evaluate(() => {
        const r = window.overstep.replay, tl = document.getElementById("timeline");
        r.pause();
        tl.value = "500";
        tl.dispatchEvent(new Event("input"));
        return { t: r.t - r.t0, half: (r.t1 - r.t0) / 2 };
      });
      assert.ok(Math.abs(mid.t - mid.half) < 0.05 * 2 * mid.half + 0.1, `seek to ${mid.t} of ${2 * mid.half} s`);
      await until("robot drawn after the seek", async () => (await robotPixels(page)) > 200, 20000, 250);
      await page.click("#play");
      await until("playing on from the middle", () => page.evaluate((t) => window.overstep.replay.t - window.overstep.replay.t0 > t + 0.5, mid.t), 20000, 250);
      await page.screenshot({ path: join(root, "docs", "images", "dashboard-replay.png") });
      assert.deepEqual(problems, [], `console errors in replay: ${problems.join("\n")}`);
    } finally {
      if (context) await context.close();
      rmSync(profile, { recursive: true, force: true });
      await d.stop();
      d.cleanup();
    }
  });
}
