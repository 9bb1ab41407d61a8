// The runs viewer: a results folder's (or a run database's) runs in a filterable table; any number of them,
// of any boards, overlaid - at their record start or aligned at their step - with every recorded field
// (bench/dashboard/runs.py), zoom (drag, wheel; a zoomed window is fetched again at full resolution), a
// cursor readout, and exports: CSV of the window (the rows pneumo-bench export writes) and PNG with the legend.
import { $, escapeHtml, getJson, num } from "./core.js";
import { COLORS, download, exportPng, Legend, selectedRange, zoomPan } from "./plots.js";

const POINTS = 4000;
const DEFAULT_FIELDS = new Set(["position_mm", "force_n", "pwm", "setpoint_mm", "setpoint_n"]);
const SCALES = { mm: { side: 3, label: "position (mm)" }, N: { side: 1, label: "force (N)" },
  PWM: { side: 1, label: "PWM" } };
// A run is a colour; its fields are told apart by line style.
const STYLE = { position_mm: { width: 1.6 }, force_n: { width: 1.2, dash: [9, 3, 2, 3] }, pwm: { width: 0.8, dash: [1, 2] },
  setpoint_mm: { width: 1, dash: [6, 4] }, setpoint_n: { width: 1, dash: [6, 4] }, setpoint_pwm: { width: 1, dash: [3, 3] },
  mode: { width: 1, dash: [1, 4] }, status: { width: 1, dash: [1, 4] }, faults: { width: 1, dash: [1, 4] },
  seq: { width: 1, dash: [1, 4] } };

export class RunsView {
  constructor() {
    this.list = [];
    this.rows = [];           // one per (run, board)
    this.chosen = new Map();  // row id -> row
    this.loaded = new Map();  // row id -> the run's data (whole run)
    this.zoomed = new Map();  // row id -> the run's data in the zoomed window
    this.fields = [];
    this.shown = new Set(DEFAULT_FIELDS);
    this.range = null;
    this.plot = null;
    this.legend = null;
    this.path = null;
    this.refreshTimer = null;
    $("runs-form").onsubmit = (e) => { e.preventDefault(); this.open().catch(() => {}); };
    $("runs-filter").oninput = () => this.renderTable();
    $("runs-align").onchange = () => { this.range = null; this.zoomed.clear(); this.draw(); };
    $("runs-reset").onclick = () => this.setRange(null);
    $("runs-png").onclick = () => this.downloadPng();
    $("runs-csv").onclick = () => this.downloadCsv();
  }

  // --- the table -------------------------------------------------------------------------------------------
  async open(path) {
    if (path !== undefined) $("runs-path").value = path;
    $("runs-error").textContent = "";
    try {
      const body = await getJson(`/api/runs?path=${encodeURIComponent($("runs-path").value)}`);
      this.path = body.path;
      this.list = body.runs;
      this.rows = body.runs.flatMap((r) => (r.boards.length ? r.boards : [""]).map((board) =>
        ({ ...r, board, id: `${r.db}#${r.run_id}@${board}` })));
      for (const id of [...this.chosen.keys()]) if (!this.rows.some((r) => r.id === id)) this.chosen.delete(id);
      this.renderTable();
      const bad = body.unreadable || [];
      if (bad.length) $("runs-error").textContent = `not readable, left out: ${bad.map((b) => b.error).join("; ")}`;
      return body;
    } catch (err) {
      $("runs-error").textContent = String(err.message || err);
      throw err;
    }
  }

  // A campaign's run finished: list again what the folder now holds (at most every 2 s).
  refreshSoon() {
    if (this.refreshTimer || !$("runs-path").value) return;
    this.refreshTimer = setTimeout(() => { this.refreshTimer = null; this.open().catch(() => {}); }, 2000);
  }

  filtered() {
    const words = $("runs-filter").value.toLowerCase().split(/\s+/).filter(Boolean);
    return this.rows.filter((r) => {
      const text = [r.label, r.column, r.experiment, r.kind, r.status, r.board].join(" ").toLowerCase();
      return words.every((w) => text.includes(w));
    });
  }

  renderTable() {
    const rows = this.filtered();
    const tbody = $("runs-table").querySelector("tbody");
    tbody.innerHTML = "";
    for (const r of rows) {
      const tr = document.createElement("tr");
      tr.dataset.id = r.id;
      tr.innerHTML = `<td><input type="checkbox" ${this.chosen.has(r.id) ? "checked" : ""}></td>` +
        [r.label, r.column, r.experiment, r.kind, r.status, r.board, String(r.samples), r.started.slice(0, 19)]
          .map((t) => `<td>${escapeHtml(t)}</td>`).join("");
      tr.querySelector("input").onchange = (e) => this.choose(r, e.target.checked);
      tbody.appendChild(tr);
    }
    $("runs-count").textContent = `${rows.length} of ${this.rows.length} shown`;
  }

  async choose(row, on) {
    if (on) this.chosen.set(row.id, row); else this.chosen.delete(row.id);
    this.zoomed.clear();
    return this.draw();
  }

  async chooseIndex(indexes) {
    this.chosen.clear();
    for (const i of indexes) this.chosen.set(this.rows[i].id, this.rows[i]);
    this.renderTable();
    return this.draw();
  }

  // --- the data ----------------------------------------------------------------------------------------------
  query(r, extra = "") {
    return `db=${encodeURIComponent(r.db)}&run=${r.run_id}&board=${encodeURIComponent(r.board)}${extra}`;
  }

  async fetchAll() {
    for (const [id, r] of this.chosen) if (!this.loaded.has(id)) this.loaded.set(id, await getJson(`/api/run?${this.query(r, `&points=${POINTS}`)}`));
  }

  shift(id) {
    const data = this.loaded.get(id);
    return $("runs-align").value === "step" && data && data.step_s !== null ? data.step_s : 0;
  }

  async fetchWindow() {
    this.zoomed.clear();
    if (!this.range) return;
    for (const [id, r] of this.chosen) {
      const s = this.shift(id);
      this.zoomed.set(id, await getJson(`/api/run?${this.query(r, `&points=${POINTS}&from_s=${this.range[0] + s}&to_s=${this.range[1] + s}`)}`));
    }
  }

  renderFields() {
    const box = $("runs-fields");
    if (box.childElementCount === this.fields.length) return;
    box.innerHTML = this.fields.map((f) => `<label title="${escapeHtml(f.doc)}"><input type="checkbox" value="${f.name}"` +
      `${this.shown.has(f.name) ? " checked" : ""}> ${escapeHtml(f.label)}${f.unit ? ` (${escapeHtml(f.unit)})` : ""}</label>`).join("");
    box.querySelectorAll("input").forEach((input) => {
      input.onchange = () => { if (input.checked) this.shown.add(input.value); else this.shown.delete(input.value); this.draw(); };
    });
  }

  // --- the plot ----------------------------------------------------------------------------------------------
  async draw() {
    const box = $("runs-chart");
    if (!this.chosen.size) {
      if (this.plot) { this.plot.destroy(); this.plot = null; }
      box.innerHTML = "";
      $("runs-png").disabled = $("runs-csv").disabled = true;
      return null;
    }
    await this.fetchAll();
    const first = this.loaded.get(this.chosen.keys().next().value);
    this.fields = first.fields;
    this.renderFields();
    const fields = this.fields.filter((f) => this.shown.has(f.name));
    const tables = [], series = [{ label: "time (s)" }];
    let runIndex = 0;
    for (const [id] of this.chosen) {
      const data = this.zoomed.get(id) || this.loaded.get(id);
      const s = this.shift(id);
      const x = data.time_s.map((t) => t - s);
      tables.push([x, ...fields.map((f) => data.signals[f.name])]);
      const color = COLORS[runIndex++ % COLORS.length];
      for (const f of fields) {
        series.push({ label: `${data.label} ${data.board} · ${f.label}${f.unit ? ` (${f.unit})` : ""}`, id: `${id}|${f.name}`,
          scale: SCALES[f.unit] ? f.unit : "other", stroke: color, width: (STYLE[f.name] || {}).width || 1,
          dash: (STYLE[f.name] || {}).dash || [], spanGaps: false, points: { show: false }, unit: f.unit, field: f.name,
          run: id });
      }
    }
    const data = tables.length > 1 ? uPlot.join(tables) : tables[0];
    const hiddenBefore = new Set(this.plot ? this.plot.series.filter((s) => !s.show).map((s) => s.id) : []);
    for (const s of series) if (hiddenBefore.has(s.id)) s.show = false;
    if (this.plot) this.plot.destroy();
    box.innerHTML = "";
    const aligned = $("runs-align").value === "step";
    const scales = { x: { time: false }, other: { auto: true } };
    const used = new Set(series.slice(1).map((s) => s.scale));
    const axes = [{ label: aligned ? "time from the step (s)" : "time from the record start (s)", labelSize: 14 }];
    for (const [unit, a] of Object.entries(SCALES)) {
      if (!used.has(unit)) continue;
      scales[unit] = { auto: true };
      axes.push({ scale: unit, side: axes.length === 1 ? 3 : 1, label: a.label, labelSize: 14, grid: { show: axes.length === 1 } });
    }
    if (used.has("other")) axes.push({ scale: "other", side: 1, label: "mode, bits, frame", labelSize: 14, grid: { show: false } });
    const labels = [...this.chosen.keys()].map((id) => this.loaded.get(id).label);
    this.title = labels.length > 1 ? labels.join(" vs ") : labels[0];
    const view = this;
    this.plot = new uPlot({
      width: Math.max(600, box.clientWidth - 4), height: 460, title: this.title, legend: { show: false },
      cursor: { drag: { x: true, y: false, setScale: false } },
      scales, axes, series,
      hooks: {
        setSelect: [(u) => { const r = selectedRange(u); u.setSelect({ width: 0 }, false); if (r) view.setRange(r); }],
        setCursor: [(u) => view.cursorMoved(u)],
      },
    }, data, box);
    if (this.range) this.plot.setScale("x", { min: this.range[0], max: this.range[1] });
    const legendBox = document.createElement("div");
    legendBox.className = "legend";
    box.appendChild(legendBox);
    this.legend = new Legend(legendBox);
    this.legend.build(this.plot, series);
    zoomPan(this.plot, (r) => this.setRange(r));
    $("runs-png").disabled = $("runs-csv").disabled = false;
    const info = [...this.chosen.keys()].map((id) => {
      const d = this.zoomed.get(id) || this.loaded.get(id);
      return `${d.label} ${d.board}: ${d.shown} of ${d.samples} samples${d.decimated ? " (decimated min/max)" : ""}` +
        (aligned ? `, step at ${d.step_s === null ? "n/a (not aligned)" : `${num(d.step_s, 2)} s`}` : "");
    });
    $("runs-info").textContent = info.join("; ");
    return { title: this.title, series: series.length - 1 };
  }

  async setRange(range) {
    this.range = range;
    await this.fetchWindow();
    return this.draw();
  }

  cursorMoved(u) {
    const idx = u.cursor.idx;
    const el = $("runs-readout");
    if (idx === null || idx === undefined) { el.textContent = ""; return; }
    const parts = [`t ${num(u.data[0][idx], 3)} s`];
    u.series.forEach((s, i) => {
      if (i === 0 || !s.show) return;
      const v = u.data[i][idx];
      if (v !== null && v !== undefined) parts.push(`${s.label} ${num(v, 3)}`);
    });
    el.textContent = parts.join(" · ");
  }

  // --- exports -----------------------------------------------------------------------------------------------
  window() {
    const u = this.plot;
    return u ? [u.scales.x.min, u.scales.x.max] : null;
  }

  csvUrls() {
    const [a, b] = this.window();
    return [...this.chosen].map(([id, r]) => {
      const s = this.shift(id);
      return { id, url: `/api/csv?${this.query(r, `&from_s=${a + s}&to_s=${b + s}`)}` };
    });
  }

  downloadCsv() {
    for (const { url } of this.csvUrls()) download(url, "");
  }

  png() {
    return this.plot ? exportPng(this.plot, this.title, this.legend.items()) : null;
  }

  downloadPng() {
    const url = this.png();
    if (url) download(url, `${(this.title || "run").replace(/[^A-Za-z0-9._-]+/g, "_").slice(0, 120)}.png`);
  }
}
