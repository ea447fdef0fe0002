// Live multi-series plots (uPlot) against their set-points, window 30 s .. 10 min. The gap plot
// sits in the dive view, the others in the setup view. Axes keep a readable minimum span (a
// signal at rest is not stretched to fill the plot) and legends show the newest values unless
// the cursor is on the plot.

const MAX_WINDOW_S = 600;
const MAX_POINTS = 16000; // 10 min at 25 Hz plus margin

const CHARTS = [
  { id: "gap", dive: true, span: 0.4, title: "Gap vs target (m)", series: [["gap_m", "gap", "#58a6ff"], ["target_gap_m", "target", "#f0883e", [6, 4]]] },
  { id: "length", span: 2, title: "Deployed length (m)", series: [["length_m", "length", "#3fb950"], ["target_length_m", "target", "#f0883e", [6, 4]]] },
  { id: "feeder", span: 0.2, title: "Feeder speed (m/s)", series: [["feeder_speed_m_s", "measured", "#d2a8ff"], ["target_line_speed_m_s", "target", "#f0883e", [6, 4]]] },
  { id: "rov", span: 1, title: "ROV speed (m/s) and depth (m)", series: [["rov_speed_m_s", "speed", "#79c0ff"], ["depth_m", "depth", "#ff7b72"]] },
];

/** A y range of at least ``span`` around the data (uPlot's range function). */
function rangeWithSpan(span) {
  return (u, min, max) => {
    if (min === null || max === null || !Number.isFinite(min) || !Number.isFinite(max)) return [-span / 2, span / 2];
    if (max - min >= span) { const pad = 0.05 * (max - min); return [min - pad, max + pad]; }
    const mid = (min + max) / 2;
    return [mid - span / 2, mid + span / 2];
  };
}

export class Plots {
  constructor(container, diveContainer) {
    this.container = container;
    this.diveContainer = diveContainer || container;
    this.windowS = 60;
    this.t = [];
    this.cols = {};
    for (const c of CHARTS) for (const [key] of c.series) this.cols[key] = [];
    this.charts = [];
    this.dirty = false;
    this.t0 = null;
    if (typeof uPlot === "undefined") { container.textContent = "uPlot failed to load"; return; }
    for (const c of CHARTS) {
      const div = document.createElement("div");
      div.id = `plot-${c.id}`;
      (c.dive ? this.diveContainer : container).appendChild(div);
      const opts = {
        title: c.title, width: 460, height: c.dive ? 230 : 200,
        scales: { x: { time: false }, y: { range: rangeWithSpan(c.span) } },
        axes: [{ stroke: "#8b98a5", grid: { stroke: "#2d3843" }, label: "t (s)" }, { stroke: "#8b98a5", grid: { stroke: "#2d3843" } }],
        series: [{ label: "t" }, ...c.series.map(([, label, stroke, dash]) => ({ label, stroke, width: 1.5, dash, spanGaps: false }))],
      };
      const chart = new uPlot(opts, [[], ...c.series.map(() => [])], div);
      this.charts.push({ spec: c, chart, div });
    }
    this.resize = () => {
      for (const { spec, chart, div } of this.charts) {
        const w = div.clientWidth || div.parentElement.clientWidth;
        if (!w) continue; // hidden view: sized when shown
        const h = spec.dive ? Math.max(140, Math.min(300, (div.parentElement.clientHeight || 260) - 80)) : 200;
        chart.setSize({ width: Math.max(240, w), height: h });
      }
    };
    window.addEventListener("resize", this.resize);
    setTimeout(this.resize, 0);
    setInterval(() => this.redraw(), 200);
  }

  chart(id) { const c = this.charts.find((x) => x.spec.id === id); return c ? c.chart : null; }

  setWindow(seconds) { this.windowS = Math.min(MAX_WINDOW_S, Math.max(30, seconds)); this.dirty = true; }

  push(state) {
    if (this.t.length && state.t_s <= this.t[this.t.length - 1]) {
      if (state.t_s < this.t[this.t.length - 1] - 1) this.clear(); // runtime restarted
      else return;
    }
    this.t.push(state.t_s);
    for (const key in this.cols) this.cols[key].push(state[key] ?? null);
    if (this.t.length > MAX_POINTS) {
      const drop = this.t.length - MAX_POINTS;
      this.t.splice(0, drop);
      for (const key in this.cols) this.cols[key].splice(0, drop);
    }
    this.dirty = true;
  }

  clear() { this.t.length = 0; for (const key in this.cols) this.cols[key].length = 0; }

  redraw() {
    if (!this.dirty || !this.t.length) return;
    this.dirty = false;
    const tEnd = this.t[this.t.length - 1];
    const tStart = tEnd - this.windowS;
    // binary search for the window start
    let lo = 0, hi = this.t.length - 1;
    while (lo < hi) { const mid = (lo + hi) >> 1; if (this.t[mid] < tStart) lo = mid + 1; else hi = mid; }
    const i0 = lo;
    const t = this.t.slice(i0);
    for (const { spec, chart } of this.charts) {
      chart.setData([t, ...spec.series.map(([key]) => this.cols[key].slice(i0))]);
      // the legend shows the newest values while the cursor is off the plot
      if (chart.cursor.left === undefined || chart.cursor.left < 0) chart.setLegend({ idx: t.length - 1 });
    }
  }
}
