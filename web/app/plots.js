// Live scrolling plots (uPlot): a ring of the last `span` seconds per plot, redrawn at ~10 Hz.
import uPlot from "uplot";

const palette = ["#e8a33d", "#5ab0f0", "#7bd88f", "#f06a6a", "#c792ea", "#f2d35e", "#4fd6c8", "#ff9cce",
  "#9aa5ff", "#d0d0d0", "#b5e86a", "#ffb07a", "#6ad0ff", "#e0e0a0", "#a0e0c0", "#ffd0a0"];

export class LivePlot {
  constructor(parent, title, unit, span = 20) {
    this.span = span;
    this.title = title;
    this.unit = unit;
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
        series: [{ label: "t [s]" }, ...this.names.map((n, i) => ({ label: n, stroke: palette[i % palette.length], width: 1.4, spanGaps: false }))],
      }, this.data, this.el);
      this.t0 = t;
    }
    const x = t - this.t0;
    this.data[0].push(x);
    this.names.forEach((n, i) => {
      const v = values[n];
      this.data[i + 1].push(typeof v === "number" && Number.isFinite(v) ? v : null);
    });
    while (this.data[0].length > 2 && this.data[0][0] < x - this.span) for (const a of this.data) a.shift();
    this.samples++;
  }

  draw() {
    if (this.plot) this.plot.setData(this.data);
  }
}
