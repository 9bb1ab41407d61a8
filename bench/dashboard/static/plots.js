// uPlot helpers the live tiles and the runs viewer share: a legend that toggles series and draws the same
// swatches a PNG export draws, shaded bands (gaps) under the traces, an x axis in device seconds across
// restarts, wheel zoom and shift-drag pan, and a PNG export with title and legend.

export const COLORS = ["#1f77b4", "#d62728", "#2ca02c", "#9467bd", "#ff7f0e", "#8c564b", "#e377c2", "#17becf",
  "#7f7f7f", "#bcbd22"];

// One series' line as a small canvas (or drawn into ctx at x, y): what the legend shows and the PNG carries.
export function drawSwatch(ctx, x, y, s, width = 22) {
  ctx.save();
  ctx.strokeStyle = s.stroke || "#000";
  ctx.lineWidth = Math.max(1.5, s.width || 1);
  ctx.setLineDash(s.dash || []);
  ctx.beginPath();
  ctx.moveTo(x, y);
  ctx.lineTo(x + width, y);
  ctx.stroke();
  ctx.restore();
}

// The legend's swatch as inline SVG: a canvas per swatch would be a composited layer of its own, and a page
// of 16 tiles with 8 series each would commit 128 of them every frame.
function swatch(s) {
  const ns = "http://www.w3.org/2000/svg";
  const svg = document.createElementNS(ns, "svg");
  svg.setAttribute("width", "24"); svg.setAttribute("height", "10");
  const line = document.createElementNS(ns, "line");
  line.setAttribute("x1", "1"); line.setAttribute("x2", "23"); line.setAttribute("y1", "5"); line.setAttribute("y2", "5");
  line.setAttribute("stroke", s.stroke || "#000");
  line.setAttribute("stroke-width", String(Math.max(1.5, s.width || 1)));
  if (s.dash && s.dash.length) line.setAttribute("stroke-dasharray", s.dash.join(" "));
  svg.appendChild(line);
  return svg;
}

// A legend of the plot's series (all but x): click an entry to hide or show its series.
export class Legend {
  constructor(el, onToggle) {
    this.el = el;
    this.onToggle = onToggle;
    this.entries = [];
  }

  build(u, series) {
    this.u = u;
    this.el.innerHTML = "";
    this.entries = series.map((s, i) => {
      if (i === 0) return null;
      const item = document.createElement("span");
      item.className = "item";
      item.dataset.series = s.id || s.label;
      item.title = s.doc || "click: hide or show";
      item.append(swatch(s), document.createTextNode(s.label));
      item.onclick = () => this.toggle(i);
      this.el.appendChild(item);
      return item;
    });
    this.sync();
  }

  toggle(i, show) {
    const s = this.u.series[i];
    const want = show === undefined ? !s.show : show;
    this.u.setSeries(i, { show: want });
    this.sync();
    if (this.onToggle) this.onToggle(i, want);
  }

  sync() {
    this.entries.forEach((item, i) => { if (item) item.classList.toggle("off", !this.u.series[i].show); });
  }

  // Mark the entries of series that carry nothing now (`used`: the series indices that do), so a tile's
  // legend says which of its lines its board's mode draws; they stay clickable.
  markUsed(used, why) {
    this.entries.forEach((item, i) => {
      if (!item) return;
      const unused = !used.has(i);
      item.classList.toggle("unused", unused);
      item.title = unused ? why : (this.u.series[i].doc || "click: hide or show");
    });
  }

  items() {
    return this.u.series.map((s, i) => ({ label: s.label, stroke: s._stroke || s.stroke, dash: s.dash, width: s.width,
      show: s.show, i })).filter((s) => s.i > 0 && s.show);
  }
}

// Shaded bands under the traces: getBands() -> [{from, to, color, label?}] in x units; marks() -> [{x, label}].
export function bandsHook(getBands, getMarks) {
  return (u) => {
    const bands = getBands(), marks = getMarks ? getMarks() : [];
    if (!bands.length && !marks.length) return;
    const ctx = u.ctx, top = u.bbox.top, height = u.bbox.height;
    ctx.save();
    for (const b of bands) {
      const a = u.valToPos(b.from, "x", true), z = u.valToPos(b.to, "x", true);
      if (z < u.bbox.left || a > u.bbox.left + u.bbox.width) continue;
      ctx.fillStyle = b.color;
      ctx.fillRect(Math.min(a, z - 2), top, Math.max(2, z - a), height);
    }
    for (const m of marks) {
      const x = u.valToPos(m.x, "x", true);
      if (x < u.bbox.left || x > u.bbox.left + u.bbox.width) continue;
      ctx.strokeStyle = "#444"; ctx.setLineDash([3, 3]); ctx.lineWidth = 1;
      ctx.beginPath(); ctx.moveTo(x, top); ctx.lineTo(x, top + height); ctx.stroke();
      ctx.fillStyle = "#444"; ctx.font = `${Math.round(10 * devicePixelRatio)}px sans-serif`;
      ctx.fillText(m.label, x + 3, top + 11 * devicePixelRatio);
    }
    ctx.restore();
  };
}

// An x axis in device seconds although the plot's x is a timeline that continues across device restarts:
// segments() -> [[first_tick, offset], ...] (timeline tick = device tick + offset from first_tick on).
export function deviceTimeAxis(segments, tickS, extra = {}) {
  const segmentAt = (x, segs) => {
    let off = 0;
    for (const [first, offset] of segs) { if (x >= first * tickS - 1e-9) off = offset; else break; }
    return off * tickS;
  };
  const shown = { labels: [] };
  return {
    label: "device time (s)", labelSize: 14, size: 34, ...extra,
    shown,
    splits: (u, axisIdx, min, max, incr) => {
      const segs = segments();
      if (!segs.length || !(incr > 0)) return [];
      const out = [];
      segs.forEach(([first, offset], i) => {
        const from = Math.max(min, first * tickS), to = Math.min(max, i + 1 < segs.length ? segs[i + 1][0] * tickS : Infinity);
        if (from > to) return;
        const off = offset * tickS;
        for (let d = Math.ceil((from - off) / incr - 1e-9) * incr; d + off <= to + 1e-9; d += incr) out.push(d + off);
      });
      return out;
    },
    values(u, splits, axisIdx, space, incr) {
      const segs = segments();
      const digits = Math.max(0, Math.min(3, -Math.floor(Math.log10(incr || 1) + 1e-9)));
      shown.labels = splits.map((x) => Math.max(0, x - segmentAt(x, segs)).toFixed(digits));
      return shown.labels;
    },
    deviceSeconds: (x) => Math.max(0, x - segmentAt(x, segments())),
  };
}

// Wheel zooms x around the pointer, shift-drag pans, double-click resets: onRange([min, max] | null).
export function zoomPan(u, onRange) {
  const over = u.over;
  over.addEventListener("wheel", (e) => {
    e.preventDefault();
    const { min, max } = u.scales.x;
    const at = u.posToVal(e.offsetX, "x");
    const f = e.deltaY < 0 ? 0.8 : 1.25;
    onRange([at - (at - min) * f, at + (max - at) * f]);
  }, { passive: false });
  let drag = null;
  over.addEventListener("mousedown", (e) => {
    if (!e.shiftKey) return;
    e.stopPropagation();
    drag = { x: e.clientX, min: u.scales.x.min, max: u.scales.x.max };
  }, true);
  window.addEventListener("mousemove", (e) => {
    if (!drag) return;
    const dx = (e.clientX - drag.x) / u.bbox.width * devicePixelRatio * (drag.max - drag.min);
    onRange([drag.min - dx, drag.max - dx]);
  });
  window.addEventListener("mouseup", () => { drag = null; });
  over.addEventListener("dblclick", () => onRange(null));
}

// The x range a drag selected (uPlot's select box), or null.
export function selectedRange(u) {
  if (!u.select || u.select.width < 3) return null;
  return [u.posToVal(u.select.left, "x"), u.posToVal(u.select.left + u.select.width, "x")];
}

// The plot as a PNG with its title above and its legend (swatches and labels) below, in as many columns as
// the longest label allows.
export function exportPng(u, title, items) {
  const src = u.ctx.canvas;
  const measure = document.createElement("canvas").getContext("2d");
  measure.font = "13px sans-serif";
  const swatchW = 30, gap = 24, pad = 40, lineH = 20;
  const widest = Math.max(60, ...items.map((s) => measure.measureText(s.label).width));
  const colW = swatchW + 8 + widest + gap;
  const cols = Math.max(1, Math.floor((src.width - 20) / colW));
  const rows = Math.ceil(items.length / cols);
  const out = document.createElement("canvas");
  out.width = src.width; out.height = src.height + pad + rows * lineH + 14;
  const ctx = out.getContext("2d");
  ctx.fillStyle = "#fff"; ctx.fillRect(0, 0, out.width, out.height);
  ctx.fillStyle = "#111"; ctx.font = "16px sans-serif";
  ctx.fillText(title, 10, 26);
  ctx.drawImage(src, 0, pad);
  ctx.font = "13px sans-serif";
  items.forEach((s, i) => {
    const x = 10 + (i % cols) * colW, y = src.height + pad + 16 + Math.floor(i / cols) * lineH;
    drawSwatch(ctx, x, y - 5, { ...s, width: Math.max(3, (s.width || 1) * 2) }, swatchW);
    ctx.fillStyle = "#111";
    ctx.fillText(s.label, x + swatchW + 8, y);
  });
  return out.toDataURL("image/png");
}

export function download(url, name) {
  const a = document.createElement("a");
  a.href = url; a.download = name;
  document.body.appendChild(a); a.click(); a.remove();
}
