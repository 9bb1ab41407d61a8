// The live tiles: one per board, drawn with uPlot at the server's frame rate whatever the telemetry rate.
// Each shows what the board does in its mode - position and its target, force and its setpoint, r_F on the
// force axis in compliance with the target x_d, ks and kI beside it, PWM on its own axis - the mode by name,
// its latched faults with what they mean and how to clear them, who holds it, and the link's health.
// A tile can be paused (the data keeps arriving), zoomed (drag, wheel) and panned (shift-drag); paused, it
// reads the exact samples of its window from the server, so the cursor shows the samples themselves.
import { $, BUCKET, clock, duration, escapeHtml, faultInfo, getJson, latency, modeInfo, now, num, RAW, sendCommand,
  serverNow, state } from "./core.js";
import { bandsHook, deviceTimeAxis, Legend, selectedRange, zoomPan } from "./plots.js";

const TEXT_MS = 200;              // a tile's words are rewritten 5 times a second (layout costs more than a plot)
const PX_PER_BUCKET = 3;         // a min/max pair every 3 px: every peak still shows, at a third fewer points
const CHART_H = 180;
const GAP_COLORS = { link: "rgba(214,39,40,0.28)", dropped: "rgba(214,39,40,0.28)",
  unrecorded: "rgba(255,127,14,0.35)", unavailable: "rgba(148,103,189,0.35)", outage: "rgba(120,120,120,0.30)" };
// Where each field sits in a raw row (R) and a bucket (B), by name: filled from the server's welcome, which
// lists both from the record specification (bench/records.py), so the page never counts columns itself.
const R = RAW;
const B = BUCKET;
// Sample fields the readout words already show in their own way; any other field of the welcome's descriptor
// is shown as "name value unit", so a field added to the specification appears on the page with no edit here.
const SHOWN = new Set(["board", "tick", "position_mm", "force_n", "pwm", "setpoint", "mode", "status", "faults", "seq"]);
const IDLE = 0;

// The series of a tile, in uPlot order after x; `unit` labels the readout.
const SERIES = [
  { id: "position", label: "position", scale: "mm", unit: "mm", stroke: "#1f77b4", width: 1 },
  { id: "target", label: "target", scale: "mm", unit: "mm", stroke: "#1f77b4", width: 1, dash: [6, 4] },
  { id: "x_d", label: "x_d target", scale: "mm", unit: "mm", stroke: "#17becf", width: 1, dash: [2, 3] },
  { id: "force", label: "force", scale: "N", unit: "N", stroke: "#d62728", width: 1 },
  { id: "force_sp", label: "force setpoint", scale: "N", unit: "N", stroke: "#d62728", width: 1, dash: [6, 4] },
  { id: "r_F", label: "r_F", scale: "N", unit: "N", stroke: "#ff7f0e", width: 1 },
  { id: "pwm", label: "PWM", scale: "pwm", unit: "", stroke: "rgba(110,110,110,0.55)", width: 1 },
  { id: "pwm_sp", label: "PWM command", scale: "pwm", unit: "", stroke: "#8c564b", width: 1 },
];
// Every line 1 px wide: the canvas draws those on its hairline path, and 16 tiles of 1.4 px lines cost four
// times as much to commit every frame (measured in headless Chromium). Dashes only on step signals (a target,
// a setpoint): a dashed line along a dense trace - r_F follows the force, an excitation's command switches
// every few ticks - costs the canvas several times a solid one.
const S = Object.fromEntries(SERIES.map((s, i) => [s.id, i + 1]));
const hidden = new Set(JSON.parse(localStorage.getItem("pneumo-dashboard-hidden") || "[]"));

function setpointSeries(mode) {
  if (mode === IDLE) return null;
  const m = modeInfo(mode);
  if (m.setpoint_unit === "mm") return S.target;
  if (m.setpoint_unit === "N") return m.setpoint_label === "r_F" ? S.r_F : S.force_sp;
  return S.pwm_sp;
}

export class Tile {
  constructor(key, index, grid) {
    this.key = key;
    this.index = index;
    this.buckets = new Map();   // k -> bucket row
    this.completeUpTo = 0;      // buckets below this index are complete
    this.tail = [];             // raw samples not yet inside a complete bucket
    this.gaps = [];
    this.timeline = [];         // [[first_tick, offset], ...]
    this.lastTick = null;
    this.bstate = null;
    this.xd = [];               // [[tick, x_d mm]] as the registers were read
    this.pending = [];
    this.dirty = false;
    this.paused = false;
    this.range = null;          // the x range while zoomed or paused
    this.exact = null;          // {from, to, rows} exact samples of a paused window
    this.faultsShown = -1;
    this.stats = { raw: 0, drawn: 0, filled: 0, gaps: 0, resets: 0,
      lost: { link: 0, dropped: 0, unrecorded: 0, unavailable: 0, outage: 0 } };
    this.lastReply = null;
    this.build(grid);
  }

  // --- the element ---------------------------------------------------------------------------------------
  build(grid) {
    const el = document.createElement("section");
    el.className = "tile";
    el.dataset.key = this.key;
    el.innerHTML = `<div class="tile-head"><span class="name"></span><span class="mode" title=""></span>
        <span class="tools"><button type="button" class="pause" title="freeze this tile (data keeps arriving)">pause</button>
        <button type="button" class="unzoom" title="back to the live window" hidden>live</button></span></div>
      <div class="readout"></div><div class="faults"></div>
      <div class="chart-box"><div class="chart"></div><span class="axis-title y left">position (mm)</span>
        <span class="axis-title y right1">force (N)</span><span class="axis-title y right2">PWM</span>
        <span class="axis-title x">device time (s)</span></div>
      <div class="cursor"></div><div class="legend"></div>
      <div class="health"></div><div class="owner"></div><div class="commands" hidden></div><div class="cmd-status"></div>`;
    el.querySelector(".name").textContent = this.key;
    this.el = el;
    grid.appendChild(el);
    $("empty").hidden = true;
    el.querySelector(".pause").onclick = () => this.setPaused(!this.paused);
    el.querySelector(".unzoom").onclick = () => this.setRange(null);
    const box = el.querySelector(".chart");
    this.width = Math.max(240, Math.floor(box.clientWidth || 400));
    const tile = this;
    this.axis = deviceTimeAxis(() => this.timeline, state.tickS);
    const series = [{ label: "device time" }, ...SERIES.map((s) => ({ ...s, show: !hidden.has(s.id), points: { show: false } }))];
    this.plot = new uPlot({
      width: this.width, height: CHART_H, legend: { show: false },
      cursor: { x: true, y: false, points: { show: false }, drag: { x: true, y: false, setScale: false } },
      scales: { x: { time: false, range: () => tile.xRange() }, mm: { auto: true }, N: { auto: true },
        pwm: { auto: false, range: [-260, 260] } },
      // The axes' titles are HTML beside the canvas (.axis-title): text is what a canvas redraws slowest, and
      // they never change; the canvas keeps room for them (labelSize) and draws the ticks' values.
      axes: [
        { ...this.axis, label: "", labelSize: 16, space: 70 },
        { scale: "mm", size: 40, label: "", labelSize: 16, space: 30 },
        { scale: "N", side: 1, size: 40, label: "", labelSize: 16, space: 30, grid: { show: false } },
        { scale: "pwm", side: 1, size: 34, label: "", labelSize: 16, grid: { show: false },
          values: (u, splits) => splits.map((v) => v.toFixed(0)), splits: () => [-255, 0, 255] },
      ],
      series,
      hooks: {
        drawAxes: [bandsHook(() => this.bands(), () => this.marks())],
        draw: [(u) => tile.afterDraw(u)],
        setCursor: [(u) => tile.cursorMoved(u)],
        setSelect: [(u) => { const r = selectedRange(u); u.setSelect({ width: 0 }, false); if (r) tile.setRange(r); }],
      },
    }, series.map(() => []), box);
    this.legend = new Legend(el.querySelector(".legend"), (i, show) => {
      const id = SERIES[i - 1].id;
      if (show) hidden.delete(id); else hidden.add(id);
      localStorage.setItem("pneumo-dashboard-hidden", JSON.stringify([...hidden]));
    });
    this.legend.build(this.plot, series);
    zoomPan(this.plot, (r) => this.setRange(r));
    this.renderCommands();
  }

  liveRange() {
    const end = (this.lastTick ?? 0) * state.tickS, w = state.view.window_s;
    return end < w ? [0, w] : [end - w, end];
  }

  xRange() {
    return this.range ? this.range.slice() : this.liveRange();
  }

  setRange(range) {
    this.range = range;
    this.el.querySelector(".unzoom").hidden = range === null;
    if (range !== null && !this.paused) this.setPaused(true, false);
    if (range === null && this.paused) this.setPaused(false);
    this.fetchExact();
    this.dirty = true;
  }

  setPaused(paused, keepRange = true) {
    this.paused = paused;
    this.el.querySelector(".pause").classList.toggle("active", paused);
    this.el.querySelector(".pause").textContent = paused ? "resume" : "pause";
    if (paused && keepRange && !this.range) this.range = this.liveRange();
    if (!paused) { this.range = null; this.exact = null; this.el.querySelector(".unzoom").hidden = true; }
    this.fetchExact();
    this.dirty = true;
  }

  // A paused tile's window at full resolution, from the server's memory (the cursor reads these samples).
  fetchExact() {
    clearTimeout(this.exactTimer);
    if (!this.paused || !this.range) return;
    this.exactTimer = setTimeout(async () => {
      const [a, b] = this.range;
      const from = Math.max(0, Math.floor(a / state.tickS)), to = Math.ceil(b / state.tickS);
      try {
        const body = await getJson(`/api/live?board=${encodeURIComponent(this.key)}&from_tick=${from}&to_tick=${to}`);
        if (this.paused) { this.exact = { from, to, rows: body.rows }; this.dirty = true; }
      } catch (err) { console.warn(`live samples of ${this.key}:`, err); }
    }, 120);
  }

  clear() {
    this.buckets.clear();
    this.completeUpTo = 0;
    this.tail = [];
    this.gaps = [];
    this.pending = [];
    this.stats.resets++;
  }

  // --- what arrives ----------------------------------------------------------------------------------------
  ingest(b, sent, recv) {
    if (b.reset) this.clear();
    if (b.timeline) this.timeline = b.timeline;
    if (b.buckets) this.addBuckets(b.buckets, false);
    if (b.raw) {
      for (const row of b.raw) {
        if (this.lastTick !== null && row[R.tick] <= this.lastTick && !b.reset) continue;
        this.tail.push(row);
        this.lastTick = row[R.tick];
        this.pending.push(row[R.tick], row[R.rx], sent, recv);
        this.stats.raw++;
      }
      this.pruneTail();
    }
    if (b.gaps) for (const g of b.gaps) this.addGap(g);
    if (b.state) {
      const regs = b.state.registers;
      if (regs && regs.POSITION_SETPOINT !== undefined && (!this.bstate?.registers || this.bstate.registers.read_at !== regs.read_at)) {
        this.xd.push([b.state.tick, regs.POSITION_SETPOINT]);
        if (this.xd.length > 2000) this.xd.splice(0, 1000);
      }
      this.bstate = this.bstate && !b.state.mode ? { ...this.bstate, ...b.state } : b.state;
      if (this.lastTick === null || b.state.tick > this.lastTick) this.lastTick = b.state.tick;
    }
    if (!this.paused) this.dirty = true;
  }

  addBuckets(rows, filled) {
    for (const row of rows) {
      this.buckets.set(row[B.k], row);
      if (row[B.k] + 1 > this.completeUpTo) this.completeUpTo = row[B.k] + 1;
      if (filled) this.stats.filled += row[B.n];
    }
    this.pruneTail();
    if (!this.paused) this.dirty = true;
  }

  addGap(g) {
    if (this.gaps.some((h) => h[0] === g[0] && h[1] === g[1] && h[3] === g[3])) return;
    this.gaps.push(g);
    this.stats.gaps++;
    this.stats.lost[g[3]] = (this.stats.lost[g[3]] || 0) + g[2];
  }

  pruneTail() {
    const edge = this.completeUpTo * state.bt;
    let i = 0;
    while (i < this.tail.length && this.tail[i][R.tick] < edge) i++;
    if (i) this.tail.splice(0, i);
  }

  bands() {
    return this.gaps.map((g) => ({ from: g[0] * state.tickS, to: (g[1] + 1) * state.tickS, color: GAP_COLORS[g[3]] || GAP_COLORS.link }));
  }

  marks() {
    return this.timeline.slice(1).map(([first]) => ({ x: first * state.tickS, label: "device restarted" }));
  }

  xdAt(tick) {
    let value = null;
    for (const [t, v] of this.xd) { if (t <= tick) value = v; else break; }
    return value;
  }

  // --- the plot's data ------------------------------------------------------------------------------------
  data() {
    if (this.paused && this.exact) return this.exactData();
    const bt = state.bt, tickS = state.tickS;
    const [x0] = this.xRange();
    const firstK = Math.floor(x0 / tickS / bt);
    if (!this.paused) {
      for (const k of this.buckets.keys()) if (k < firstK - 2) this.buckets.delete(k);
      this.gaps = this.gaps.filter((g) => (g[1] + 1) * tickS >= x0 - state.view.window_s);
    }
    const cols = SERIES.map(() => []), x = [];
    const compliant = (mode) => modeInfo(mode).setpoint_label === "r_F";
    for (let k = firstK; k < this.completeUpTo; k++) {
      const row = this.buckets.get(k);
      const t = k * bt * tickS;
      if (!row) { x.push(t); for (const c of cols) c.push(null); continue; }
      x.push(t, t + (bt * tickS) / 2);
      cols[S.position - 1].push(row[B.position_mm_min], row[B.position_mm_max]);
      cols[S.force - 1].push(row[B.force_n_min], row[B.force_n_max]);
      cols[S.pwm - 1].push(row[B.pwm_min], row[B.pwm_max]);
      const sp = setpointSeries(row[B.mode]);
      const xd = compliant(row[B.mode]) ? this.xdAt(k * bt) : null;
      for (const id of ["target", "force_sp", "r_F", "pwm_sp"]) {
        const v = S[id] === sp ? row[B.setpoint] : null;
        cols[S[id] - 1].push(v, v);
      }
      cols[S.x_d - 1].push(xd, xd);
    }
    let prev = null;
    const period = this.bstate?.period_ticks ?? 1;
    for (const row of this.tail) {
      const t = row[R.tick];
      if (prev !== null && t - prev > period) { x.push((prev + 1) * tickS); for (const c of cols) c.push(null); }
      prev = t;
      this.pushSample(x, cols, row);
    }
    return [x, ...cols];
  }

  pushSample(x, cols, row) {
    x.push(row[R.tick] * state.tickS);
    cols[S.position - 1].push(row[R.position_mm]);
    cols[S.force - 1].push(row[R.force_n]);
    cols[S.pwm - 1].push(row[R.pwm]);
    const sp = setpointSeries(row[R.mode]);
    for (const id of ["target", "force_sp", "r_F", "pwm_sp"]) cols[S[id] - 1].push(S[id] === sp ? row[R.setpoint] : null);
    cols[S.x_d - 1].push(modeInfo(row[R.mode]).setpoint_label === "r_F" ? this.xdAt(row[R.tick]) : null);
  }

  exactData() {
    const cols = SERIES.map(() => []), x = [];
    let prev = null;
    const period = this.bstate?.period_ticks ?? 1;
    for (const row of this.exact.rows) {
      if (prev !== null && row[R.tick] - prev > period) { x.push((prev + 1) * state.tickS); for (const c of cols) c.push(null); }
      prev = row[R.tick];
      this.pushSample(x, cols, row);
    }
    return [x, ...cols];
  }

  // --- drawing --------------------------------------------------------------------------------------------
  isStale() {
    const s = this.bstate;
    if (!state.connected || !s || state.link.state === "down" || s.bench_online === false) return true;
    return serverNow() - s.rx_ms > (state.welcome?.stale_s ?? 1) * 1000;
  }

  draw() {
    this.el.classList.toggle("stale", this.isStale());
    const t = performance.now();
    if (t - (this.textAt || 0) >= TEXT_MS) { this.textAt = t; this.renderText(); }
    if (!this.dirty) return false;
    this.dirty = false;
    this.drawing = this.pending;
    this.pending = [];
    this.plot.setData(this.data());
    if (this.range) this.plot.setScale("x", { min: this.range[0], max: this.range[1] });
    return true;
  }

  afterDraw() {
    const drawing = this.drawing;
    if (drawing && drawing.length) {
      const t = now();
      for (let i = 0; i < drawing.length; i += 4) latency.push(this.index, drawing[i], drawing[i + 1], drawing[i + 2], drawing[i + 3], t);
      this.stats.drawn += drawing.length / 4;
      this.drawing = null;
    }
  }

  // What every shown series holds under the cursor (a paused tile: the sample itself).
  cursorMoved(u) {
    const el = this.el.querySelector(".cursor");
    const idx = u.cursor.idx;
    if (idx === null || idx === undefined || u.data[0][idx] === undefined) { el.textContent = ""; this.cursorValues = null; return; }
    const x = u.data[0][idx];
    const values = { x, device_s: this.axis.deviceSeconds(x), tick: Math.round(x / state.tickS) };
    const parts = [`t ${values.device_s.toFixed(2)} s`];
    if (this.paused && this.exact) parts.push(`tick ${values.tick - this.offsetAt(values.tick)}`);
    SERIES.forEach((s, i) => {
      const v = u.data[i + 1][idx];
      if (!u.series[i + 1].show || v === null || v === undefined) return;
      values[s.id] = v;
      parts.push(`${s.label} ${s.scale === "pwm" ? v.toFixed(0) : v.toFixed(s.scale === "N" ? 2 : 3)}${s.unit ? ` ${s.unit}` : ""}`);
    });
    this.cursorValues = values;
    el.textContent = parts.join(" · ");
  }

  offsetAt(tick) {
    let off = 0;
    for (const [first, offset] of this.timeline) { if (tick >= first) off = offset; else break; }
    return off;
  }

  // --- words ----------------------------------------------------------------------------------------------
  // Text is set only when it changed: a tile's words are 5 updates a second, its layout none.
  setText(selector, text, html = false) {
    const el = this.el.querySelector(selector);
    const key = html ? "html" : "text";
    if (el.dataset[key] === text) return;
    el.dataset[key] = text;
    if (html) el.innerHTML = text; else el.textContent = text;
  }

  renderText() {
    const s = this.bstate;
    this.setText(".health", this.healthHtml(), true);
    if (!s) return;
    const m = modeInfo(s.mode_code);
    const badge = this.el.querySelector(".mode");
    if (badge.textContent !== m.name) {
      badge.textContent = m.name;
      badge.title = m.doc;
      const used = new Set([S.position, S.force, S.pwm, setpointSeries(s.mode_code)]);
      if (m.setpoint_label === "r_F") used.add(S.x_d);
      this.legend.markUsed(used, `not drawn in ${m.name} mode (click: hide or show)`);
    }
    const regs = s.registers || {};
    const parts = [`x ${num(s.position_mm)} mm`];
    const unit = m.setpoint_unit;
    if (s.mode_code !== IDLE && unit === "mm") parts.push(`target ${num(s.setpoint)} mm`);
    if (m.setpoint_label === "r_F" && regs.POSITION_SETPOINT !== undefined) parts.push(`x_d ${num(regs.POSITION_SETPOINT)} mm`);
    parts.push(`F ${num(s.force_n, 1)} N`);
    if (s.mode_code !== IDLE && unit === "N") parts.push(`${m.setpoint_label} ${num(s.setpoint, 1)} N`);
    if (m.setpoint_label === "r_F") {
      parts.push(`ks ${regs.KS !== undefined ? num(regs.KS, 3) : "…"} N/mm`);
      parts.push(`kI ${regs.KI !== undefined ? num(regs.KI, 3) : "…"} N/(mm s)`);
    }
    parts.push(`PWM ${s.pwm}`);
    if (s.mode_code !== IDLE && unit === "PWM") parts.push(`${m.setpoint_label} ${num(s.setpoint, 0)}`);
    for (const f of state.fields) {
      if (SHOWN.has(f.name) || !(f.name in s)) continue;
      const value = f.type === "int" ? String(s[f.name]) : num(s[f.name], 3);
      parts.push(`${f.name} ${value}${f.unit ? ` ${f.unit}` : ""}`);
    }
    this.setText(".readout", parts.join(" · "));
    const faults = faultInfo(s.faults);
    this.el.classList.toggle("fault", faults.some((f) => f.blocking));
    this.el.classList.toggle("warn", faults.length > 0 && !faults.some((f) => f.blocking));
    const lateness = regs.MAX_TICK_LATENESS_US;
    const faultKey = `${s.faults}:${lateness ?? ""}`;
    if (faultKey !== this.faultsShown) {
      this.faultsShown = faultKey;
      this.el.querySelector(".faults").innerHTML = faults.map((f) => {
        const late = f.name === "OVERRUN" && lateness !== undefined ? ` The worst tick so far started ${(lateness / 1000).toFixed(1)} ms late.` : "";
        return `<details class="${f.blocking ? "blocking" : "warning"}"><summary>${escapeHtml(f.name)}${f.blocking ? "" : " (warning)"}: ${escapeHtml(f.doc)}</summary>
          <p>${escapeHtml(f.effect)}${late}</p><p>${escapeHtml(f.clear.replace("{board}", this.key))}</p></details>`;
      }).join("");
    }
    this.setText(".owner", this.ownerText(s));
  }

  ownerText(s) {
    const parts = [];
    if (s.owner) parts.push(`held by ${s.owner}`);
    if (s.holder) parts.push(`commands: tab ${s.holder === window.dashboard?.tab ? "(this tab) " : ""}${s.holder} on a ${s.lease_ms} ms lease`);
    else if (s.lease === "lapsed") parts.push("commands: the lease lapsed, the board was put idle");
    if (s.observer) parts.push("this dashboard observes (read only)");
    return parts.join(" · ");
  }

  healthHtml() {
    const s = this.bstate, link = state.link;
    const bad = (t) => `<span class="bad">${escapeHtml(t)}</span>`;
    if (!state.connected) {
      const away = state.downSince ? (now() - state.downSince) / 1000 : 0;
      const next = state.nextTryAt ? Math.max(0, (state.nextTryAt - now()) / 1000) : 0;
      return bad(`dashboard server unreachable for ${duration(away)}; this page tries again in ${duration(next)} ` +
        `(attempt ${state.reconnects + 1}); last sample ${s ? clock(s.rx_ms) : "none"}`);
    }
    const parts = [];
    if (link.state === "down") {
      const since = link.since ? (serverNow() / 1000 - link.since) : 0;
      const retry = link.retry_at ? Math.max(0, link.retry_at - serverNow() / 1000) : null;
      parts.push(bad(`LINK DOWN ${duration(since)}: ${link.error || "lost"}` +
        (retry !== null ? `; reconnect attempt ${link.attempt} in ${duration(retry)}` : `; reconnecting (attempt ${link.attempt})`)));
    } else if (s) {
      const age = (serverNow() - s.rx_ms) / 1000;
      const staleS = state.welcome?.stale_s ?? 1;
      parts.push(age > staleS ? bad(`no sample for ${duration(age)}`) : age > staleS / 2 ? `last sample ${duration(age)} ago` : "receiving");
    }
    if (s) {
      const lost = this.stats.lost;
      parts.push(`${s.samples} samples`);
      if (s.outages) parts.push(bad(`${s.outages} outage${s.outages > 1 ? "s" : ""}: ${s.outage_lost} samples not received`));
      if (s.restarts) parts.push(bad(`device restarted ${s.restarts}x`));
      if (s.link_lost) parts.push(bad(`${s.link_lost} lost on the link`));
      if (s.dropped) parts.push(bad(`${s.dropped} dropped`));
      if (lost.unrecorded) parts.push(bad(`${lost.unrecorded} never recorded here`));
      if (lost.unavailable) parts.push(bad(`${lost.unavailable} no longer held`));
    }
    return parts.join(" · ");
  }

  // --- commands ---------------------------------------------------------------------------------------------
  renderCommands() {
    const box = this.el.querySelector(".commands");
    const enabled = state.commands.has(this.key);
    box.hidden = !enabled;
    if (!enabled || box.childElementCount) return;
    const names = Object.values(state.modes).map((m) => m.name).filter((n) => n !== "excitation");
    box.innerHTML = `<select class="cmd-mode">${names.map((n) => `<option>${n}</option>`).join("")}</select>
      <button type="button" class="cmd-mode-go">mode</button>
      <select class="cmd-sp-kind"><option value="position_mm">mm</option><option value="force_n">N</option>
      <option value="pwm">PWM</option></select><input class="cmd-sp" type="number" step="any" value="100">
      <button type="button" class="cmd-sp-go">setpoint</button>
      <input class="cmd-ks" type="number" step="any" value="1"><button type="button" class="cmd-ks-go">ks</button>
      <button type="button" class="cmd-clear">clear faults</button> <button type="button" class="stop">stop</button>`;
    const q = (c) => box.querySelector(c);
    q(".cmd-mode-go").onclick = () => this.command("mode", { mode: q(".cmd-mode").value });
    q(".cmd-sp-go").onclick = () => this.command("setpoint", { [q(".cmd-sp-kind").value]: Number(q(".cmd-sp").value) });
    q(".cmd-ks-go").onclick = () => this.command("ks", { ks_n_per_mm: Number(q(".cmd-ks").value) });
    q(".cmd-clear").onclick = () => this.command("clear_faults", {});
    q(".stop").onclick = () => this.command("stop", {});
  }

  command(name, args) {
    return sendCommand(this.key, name, args).then((reply) => {
      this.lastReply = reply;
      const out = this.el.querySelector(".cmd-status");
      out.classList.toggle("error", !reply.ok);
      if (reply.ok) {
        const back = Object.entries(reply.readback || {}).map(([r, v]) => `${r} = ${v}`).join(", ");
        out.textContent = `${name} applied; read back ${back}`;
      } else {
        out.textContent = `${name} refused: ${reply.error.code}: ${reply.error.message}`;
      }
      return reply;
    });
  }

  resize() {
    const width = Math.floor(this.el.querySelector(".chart").clientWidth);
    if (width > 0 && width !== this.width) { this.width = width; this.plot.setSize({ width, height: CHART_H }); this.dirty = true; }
  }

  // What the plot holds between two ticks: buckets whose sample count is short of a full bucket.
  coverage(fromTick, toTick) {
    const bt = state.bt, period = this.bstate?.period_ticks ?? 1, expected = Math.floor(bt / period);
    const short = [];
    let full = 0;
    for (let k = Math.ceil(fromTick / bt); (k + 1) * bt <= toTick && k < this.completeUpTo; k++) {
      const row = this.buckets.get(k);
      if (!row || row[B.n] < expected) short.push([k, row ? row[B.n] : 0]); else full++;
    }
    return { full, short, expected, bucket_ticks: bt, complete_up_to: this.completeUpTo };
  }

  summary() {
    return { key: this.key, lastTick: this.lastTick, stats: structuredClone(this.stats), state: this.bstate,
      gaps: this.gaps.slice(), timeline: this.timeline.slice(), buckets: this.buckets.size, tail: this.tail.length,
      lastReply: this.lastReply, stale: this.el.classList.contains("stale"), paused: this.paused,
      range: this.range, exact: this.exact ? this.exact.rows.length : null, cursor: this.cursorValues ?? null,
      cursorText: this.el.querySelector(".cursor").textContent, readout: this.el.querySelector(".readout").textContent,
      hidden: this.plot.series.slice(1).filter((s) => !s.show).map((s) => s.id),
      xRange: [this.plot.scales.x.min, this.plot.scales.x.max], xLabels: this.axis.shown.labels.slice() };
  }
}

// --- the grid of tiles --------------------------------------------------------------------------------------
export class Grid {
  constructor() {
    this.tiles = new Map();
    this.fps = 0;
    this.draws = 0;
    this.drawMs = 0;
    this.lastDraw = 0;
    this.fpsCount = 0;
    this.fpsSince = performance.now();
    this.fpsHistory = [];
  }

  tile(key) {
    let tile = this.tiles.get(key);
    if (!tile) {
      tile = new Tile(key, this.tiles.size, $("grid"));
      this.tiles.set(key, tile);
      this.maybeResize(tile);
    }
    return tile;
  }

  // one bucket per PX_PER_BUCKET pixels
  maybeResize(tile) {
    const width = Math.floor(tile.el.querySelector(".chart").clientWidth / PX_PER_BUCKET);
    if (width > 0 && Math.abs(width - state.view.width_px) / state.view.width_px > 0.1) {
      state.view.width_px = width;
      this.onView();
    }
  }

  onView() {}

  cursors() {
    const out = {};
    for (const [key, t] of this.tiles) {
      if (t.lastTick === null) continue;
      const s = t.bstate;
      out[key] = s && s.tick === t.lastTick ? { tick: t.lastTick, device_tick: s.device_tick, rx_ms: s.rx_ms } : { tick: t.lastTick };
    }
    return out;
  }

  reset() {
    for (const t of this.tiles.values()) { t.clear(); t.lastTick = null; }
  }

  // Tiles are redrawn on the next animation frame after a server frame (20 per second whatever the telemetry
  // rate), each tile once, so a burst of input never costs more draws and a slow draw never queues any.
  frame(ts) {
    let drew = 0;
    const t0 = performance.now();
    for (const tile of this.tiles.values()) if (tile.draw()) drew++;
    if (drew) { this.lastDraw = ts; this.drawMs += performance.now() - t0; this.draws += drew; this.fpsCount += drew; }
    if (ts - this.fpsSince >= 1000) {
      // the page's frame rate: how often a tile is redrawn, per tile, over the last second
      this.fps = (this.fpsCount * 1000) / (ts - this.fpsSince) / Math.max(1, this.tiles.size);
      this.fpsHistory.push(this.fps);
      if (this.fpsHistory.length > 600) this.fpsHistory.shift();
      this.fpsCount = 0; this.fpsSince = ts;
      $("fps").textContent = `${this.fps.toFixed(0)} fps`;
    }
  }
}
