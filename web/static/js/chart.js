// Minimal SVG line chart (no dependencies): axes with "nice" ticks, one polyline per series.

const SVG_NS = "http://www.w3.org/2000/svg";
const PALETTE = ["#2563eb", "#dc2626", "#16a34a", "#d97706", "#7c3aed", "#0891b2"];

function el(tag, attrs = {}, text) {
  const node = document.createElementNS(SVG_NS, tag);
  for (const [k, v] of Object.entries(attrs)) node.setAttribute(k, String(v));
  if (text !== undefined) node.textContent = text;
  return node;
}

/** About `count` round tick values covering [lo, hi]. */
export function niceTicks(lo, hi, count = 5) {
  if (!Number.isFinite(lo) || !Number.isFinite(hi)) return [];
  if (hi === lo) {
    const d = Math.abs(lo) > 0 ? Math.abs(lo) * 0.1 : 1;
    lo -= d;
    hi += d;
  }
  const raw = (hi - lo) / count;
  const mag = 10 ** Math.floor(Math.log10(raw));
  const step = [1, 2, 5, 10].map((m) => m * mag).find((s) => s >= raw) || 10 * mag;
  const ticks = [];
  for (let t = Math.ceil(lo / step) * step; t <= hi + step * 1e-9; t += step) ticks.push(+t.toPrecision(12));
  return ticks;
}

function fmt(v) {
  const a = Math.abs(v);
  if (a !== 0 && (a >= 1e5 || a < 1e-3)) return v.toExponential(1);
  return String(+v.toPrecision(4));
}

/**
 * Draw a line chart.
 * @param {{title: string, xLabel: string, series: {name: string, points: {x: number, y: number}[]}[]}} spec
 * @returns {SVGSVGElement}
 */
export function lineChart({ title, xLabel, series }) {
  const W = 360;
  const H = 220;
  const m = { l: 52, r: 12, t: 26, b: 36 };
  const svg = el("svg", { viewBox: `0 0 ${W} ${H}`, class: "chart", role: "img", "aria-label": title });
  svg.appendChild(el("title", {}, title));
  const pts = series.flatMap((s) => s.points).filter((p) => Number.isFinite(p.x) && Number.isFinite(p.y));
  svg.appendChild(el("text", { x: m.l, y: 16, class: "chart-title" }, title));
  if (!pts.length) {
    svg.appendChild(el("text", { x: W / 2, y: H / 2, "text-anchor": "middle", class: "muted" }, "no data yet"));
    return svg;
  }
  const xs = pts.map((p) => p.x);
  const ys = pts.map((p) => p.y);
  const xt = niceTicks(Math.min(...xs), Math.max(...xs), 4);
  const yt = niceTicks(Math.min(...ys), Math.max(...ys), 4);
  const x0 = Math.min(xt[0], ...xs);
  const x1 = Math.max(xt[xt.length - 1], ...xs);
  const y0 = Math.min(yt[0], ...ys);
  const y1 = Math.max(yt[yt.length - 1], ...ys);
  // screen = margin + (v - v0) / (v1 - v0) * extent
  const sx = (x) => m.l + ((x - x0) / (x1 - x0 || 1)) * (W - m.l - m.r);
  const sy = (y) => H - m.b - ((y - y0) / (y1 - y0 || 1)) * (H - m.t - m.b);

  const axes = el("g", { class: "axes" });
  for (const t of yt) {
    axes.appendChild(el("line", { x1: m.l, x2: W - m.r, y1: sy(t), y2: sy(t), class: "grid" }));
    axes.appendChild(el("text", { x: m.l - 4, y: sy(t) + 3, "text-anchor": "end" }, fmt(t)));
  }
  for (const t of xt) {
    axes.appendChild(el("text", { x: sx(t), y: H - m.b + 14, "text-anchor": "middle" }, fmt(t)));
  }
  axes.appendChild(el("text", { x: (W + m.l) / 2, y: H - 4, "text-anchor": "middle" }, xLabel));
  svg.appendChild(axes);

  series.forEach((s, i) => {
    const color = PALETTE[i % PALETTE.length];
    const screen = s.points
      .filter((p) => Number.isFinite(p.x) && Number.isFinite(p.y))
      .map((p) => `${sx(p.x).toFixed(1)},${sy(p.y).toFixed(1)}`);
    svg.appendChild(el("polyline", { points: screen.join(" "), fill: "none", stroke: color, "stroke-width": 1.8, class: "series" }));
    // a series at one x (a single point, or all points at one step) draws no visible line:
    // a marker at each of its distinct points
    if (new Set(screen.map((p) => p.split(",")[0])).size === 1) {
      for (const p of new Set(screen)) {
        const [cx, cy] = p.split(",");
        svg.appendChild(el("circle", { cx, cy, r: 3.5, fill: color, class: "marker" }));
      }
    }
    if (series.length > 1) {
      svg.appendChild(el("text", { x: W - m.r - 4, y: m.t + 12 * (i + 1), "text-anchor": "end", style: `fill: ${color}` }, s.name));
    }
  });
  return svg;
}
