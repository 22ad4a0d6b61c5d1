// Builds the dashboard into web/dist: one bundled script (three.js, uPlot and our code), the page,
// the styles. Served by overstepd (dashboard.assets), installed to <prefix>/share/overstep/dashboard.
import { build } from "esbuild";
import { copyFileSync, mkdirSync, rmSync } from "node:fs";
import { dirname, join } from "node:path";
import { fileURLToPath } from "node:url";

const here = dirname(fileURLToPath(import.meta.url));
const out = join(here, "dist");
rmSync(out, { recursive: true, force: true });
mkdirSync(out, { recursive: true });
await build({
  entryPoints: [join(here, "app", "main.js")],
  bundle: true,
  minify: true,
  format: "esm",
  target: "es2020",
  outfile: join(out, "app.js"),
  logLevel: "warning",
  legalComments: "linked",
});
for (const f of ["index.html", "style.css", "favicon.svg"]) copyFileSync(join(here, "app", f), join(out, f));
copyFileSync(join(here, "node_modules", "uplot", "dist", "uPlot.min.css"), join(out, "uPlot.min.css"));
console.log(`dashboard built into ${out}`);
