// The page in headless Debian chromium (playwright-core, no browser download): loads without
// console errors, draws the robot, plots advance, the e-stop latches (checked on /metrics), and
// the page reconnects when overstepd restarts. Screenshots go to docs/images/.
import { mkdirSync, mkdtempSync, rmSync } from "node:fs";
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
  test("the dashboard in chromium: robot drawn, plots advance, e-stop latches, reconnects after a restart", async () => {
    const d = new Overstepd({ port: await freePort() });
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
      await sleep(1500);
      mkdirSync(join(root, "docs", "images"), { recursive: true });
      await page.screenshot({ path: join(root, "docs", "images", "dashboard.png") });

      // Commands need the token: locked until it is given.
      assert.equal(await page.isDisabled("#estop"), true);
      await page.fill("#token", TOKEN);
      await page.click("#unlock");
      await until("commands unlocked", async () => !(await page.isDisabled("#estop")), 5000);
      assert.equal(await d.metric("overstep_control_estop"), 0);
      await page.click("#estop");
      await until("e-stop latched on /metrics", async () => (await d.metric("overstep_control_estop")) === 1, 5000);
      await until("status shows the e-stop", async () => (await page.textContent("#status")).includes("LATCHED"), 20000);
      await page.screenshot({ path: join(root, "docs", "images", "dashboard-estop.png") });

      assert.deepEqual(problems, [], `console errors: ${problems.join("\n")}`);

      // overstepd restarts: the page reconnects by itself and the stream resumes. While it is
      // down, chromium reports each refused reconnection attempt on the console: expected.
      assert.equal(await d.stop(), 0, d.log);
      await until("page shows the disconnect", async () => (await page.textContent("#conn")).includes("disconnected"), 20000);
      await d.start();
      const m0 = await page.evaluate(() => window.overstep.stats.messages);
      await until("page live again", async () => (await page.textContent("#conn")).startsWith("live"), 20000);
      await until("messages after the restart", async () => (await page.evaluate(() => window.overstep.stats.messages)) > m0 + 30, 20000);
      await until("robot drawn again", async () => (await robotPixels(page)) > 200, 20000, 250);
      const unexpected = problems.filter((p) => !/WebSocket connection to .* failed|ERR_CONNECTION_REFUSED/.test(p));
      assert.deepEqual(unexpected, [], `console errors: ${unexpected.join("\n")}`);
    } finally {
      if (context) await context.close();
      rmSync(profile, { recursive: true, force: true });
      await d.stop();
      d.cleanup();
    }
  });
}
