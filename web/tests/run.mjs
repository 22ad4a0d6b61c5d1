// The dashboard's end-to-end tests against the real overstepd (build/daemon/overstepd, or
// $OVERSTEP_BUILD_DIR/daemon/overstepd): the Foxglove stream with @foxglove/ws-protocol's client,
// an MCAP recording read with @mcap/core, and the page in headless Debian chromium driven by
// playwright-core. Screenshots go to docs/images/. Run: node web/tests/run.mjs
import { test } from "node:test";
import assert from "node:assert/strict";
import { existsSync } from "node:fs";
import { join } from "node:path";
import { Overstepd, freePort, until, sleep, buildDir, root, TOKEN } from "./overstepd.mjs";
import { streamTests } from "./stream.mjs";
import { mcapTests } from "./mcap.mjs";
import { browserTests } from "./browser.mjs";

const daemon = join(buildDir, "daemon", "overstepd");
if (!existsSync(daemon)) {
  console.error(`web/tests: ${daemon} is missing: build overstepd first`);
  process.exit(1);
}
if (!existsSync(join(root, "web", "dist", "index.html"))) {
  console.error("web/tests: web/dist is missing: run `npm ci && npm run build` in web/");
  process.exit(1);
}

const ctx = { Overstepd, freePort, until, sleep, TOKEN, root, test, assert };
streamTests(ctx);
mcapTests(ctx);
browserTests(ctx);
