// Live scrolling plots (uPlot): a ring of the last `span` seconds (or steps) per plot, redrawn at
// ~10 Hz.
import uPlot from "uplot";

const palette = ["#e8a33d", "#5ab0f0", "#7bd88f", "#f06a6a", "#c792ea", "#f2d35e", "#4fd6c8", "#ff9cce",
  "#9aa5ff", "#d0d0d0", "#b5e86a", "#ffb07a", "#6ad0ff", "#e0e0a0", "#a0e0c0", "#ffd0a0"];

export class LivePlot {
  // opts.x: label of the x axis; opts.points: draw each sample (per-step plots); opts.relative:
  // x from the first sample (time) rather than as given (step numbers).
  constructor(parent, title, unit, span = 20, opts = {}) {
    this.span = span;
    this.title = title;
    this.unit = unit;
    this.opts = { x: "t [s]", points: false, relative: true, ...opts };
    this.el = document.createElement("div");
    this.el.className = "plot";
    this.el.dataset.title = title;
    const h = document.createElement("h4");
    h.textContent = `${title} [${unit}]`;
    this.el.append(h);
    parent.append(this.el);
    this.names = null;
    this.data = null;
    this.plot = null;
    this.samples = 0;
    this.t0 = undefined;
  }

  // values: {name: number|null}; series are fixed by the first sample's names.
  push(t, values) {
    if (!this.names) {
      this.names = Object.keys(values);
      this.data = [[], ...this.names.map(() => [])];
      const width = Math.max(200, this.el.clientWidth || 440);
      this.plot = new uPlot({
        width, height: 130,
        scales: { x: { time: false } },
        axes: [{ stroke: "#889", grid: { stroke: "#2a2f35" } }, { stroke: "#889", grid: { stroke: "#2a2f35" }, size: 56 }],
        legend: { live: false },
        series: [{ label: this.opts.x }, ...this.names.map((n, i) => ({
          label: n, stroke: palette[i % palette.length], width: 1.4, spanGaps: this.opts.points,
          points: { show: this.opts.points, size: 5 },
        }))],
      }, this.data, this.el);
    }
    if (this.t0 === undefined) this.t0 = this.opts.relative ? t : 0;
    let x = t - this.t0;
    const xs = this.data[0];
    if (xs.length && x < xs[xs.length - 1]) {
      // Time went back (a replay was rewound): start again from here.
      this.reset();
      this.t0 = this.opts.relative ? t : 0;
      x = t - this.t0;
    }
    xs.push(x);
    this.names.forEach((n, i) => {
      const v = values[n];
      this.data[i + 1].push(typeof v === "number" && Number.isFinite(v) ? v : null);
    });
    while (xs.length > 2 && xs[0] < x - this.span) for (const a of this.data) a.shift();
    this.samples++;
  }

  // Forgets every sample (the series stay).
  reset() {
    if (!this.data) return;
    for (const a of this.data) a.length = 0;
    this.t0 = undefined;
    this.plot.setData(this.data);
  }

  draw() {
    if (this.plot) this.plot.setData(this.data);
  }
}
