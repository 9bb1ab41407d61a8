// The campaign panel (campaign run --dashboard; bench/dashboard/campaign.py builds what it shows): run N of
// M with its column, kind and the steps of its plan (fixture steps among them) marked as device time passes
// them, what the procedure in progress does (the valve calibration's probes), each finished run's verdict
// and key figures, and at the end the scorecard with a link to the report. It stays after the campaign.
import { $, clock, duration, escapeHtml, num } from "./core.js";

const FIGURES = [["rise_s", 3], ["settling_s", 3], ["overshoot_pct", 1], ["ess_pct", 2]];

// A scorecard value as people read it: 4 significant digits, "never" for an infinite time.
function figure(value) {
  if (value === null || value === undefined || value === "") return "";
  if (typeof value === "boolean") return value ? "true" : "false";
  if (value === "never") return "never";
  if (typeof value !== "number") return String(value);
  if (!Number.isFinite(value)) return "never";
  return Number(value.toPrecision(4)).toString();
}

export class CampaignView {
  constructor() {
    this.panel = null;
    this.heads = [];    // every headline shown (tests read that the page said "run N of M")
  }

  update(panel) {
    this.panel = panel;
    $("show-campaign").hidden = false;
    this.render();
  }

  render() {
    const p = this.panel;
    if (!p) return;
    const done = (p.counts.completed || 0) + (p.counts.failed || 0) + (p.counts.aborted || 0) + (p.counts.skipped || 0);
    const cur = p.current ? p.runs.find((r) => r.key === p.current.key) : null;
    const elapsed = ((p.ended ?? Date.now() / 1000) - p.started);
    let head;
    if (p.state === "running") {
      head = cur ? `Campaign ${p.name}: run ${cur.index} of ${p.total} — ${cur.key} (column ${cur.column}, kind ${cur.kind})`
        : `Campaign ${p.name}: ${done} of ${p.total} runs done`;
    } else {
      head = `Campaign ${p.name} ${p.state}: ${done} of ${p.total} runs (${p.counts.completed || 0} completed, ` +
        `${p.counts.failed || 0} failed, ${p.counts.skipped || 0} already complete) in ${duration(elapsed)}`;
    }
    $("cp-head").textContent = head;
    if (this.heads[this.heads.length - 1] !== head) this.heads.push(head);
    const fraction = (done + (cur ? p.current.fraction : 0)) / Math.max(1, p.total);
    $("cp-bar-done").style.width = `${(100 * fraction).toFixed(1)}%`;
    this.renderNow(p, cur);
    this.renderRuns(p);
    this.renderResult(p);
    $("cp-log").innerHTML = p.log.map((e) => `<li>${clock(e.time * 1000)} ${escapeHtml(e.text)}</li>`).join("");
  }

  renderNow(p, cur) {
    const box = $("cp-now");
    if (!cur) {
      box.innerHTML = p.step ? `<b>now:</b> ${escapeHtml(p.step)}` : (p.state === "running" ? "<b>now:</b> between runs" : "");
      return;
    }
    const t = p.current.fraction * cur.device_s;
    const steps = cur.steps.map((s) => `<li class="${s.t_s <= t ? "done" : ""} ${s.fixture ? "fixture" : ""}">` +
      `${num(s.t_s, 2)} s: ${s.fixture ? "fixture: " : ""}${escapeHtml(s.what)}</li>`).join("");
    box.innerHTML = `<b>now:</b> ${escapeHtml(cur.key)}, ${num(t, 1)} of ${num(cur.device_s, 1)} s of device time` +
      (p.step ? ` — ${escapeHtml(p.step)}` : "") + `<ol>${steps}</ol>`;
  }

  renderRuns(p) {
    const rows = p.runs.map((r) => {
      const figs = FIGURES.map(([f, d]) => `<td>${r.figures[f] === undefined ? "" : num(r.figures[f], d)}</td>`).join("");
      const verdict = r.verdict ?? (r.state === "running" ? "…" : "");
      const said = r.error ? `${r.summary ? `${r.summary}; ` : ""}error: ${r.error}` : (r.summary ?? "");
      return `<tr class="${r.state}" data-key="${escapeHtml(r.key)}"><td>${r.index}</td><td>${escapeHtml(r.key)}</td>` +
        `<td>${escapeHtml(r.column)}</td><td>${escapeHtml(r.kind)}</td><td>${r.state}</td>` +
        `<td class="${verdict}">${verdict}</td>${figs}<td>${escapeHtml(said)}</td></tr>`;
    });
    $("cp-runs").querySelector("tbody").innerHTML = rows.join("");
  }

  renderResult(p) {
    const box = $("cp-result");
    const result = p.result;
    if (!result && !p.error) { box.hidden = true; return; }
    box.hidden = false;
    const parts = [];
    if (p.error) parts.push(`<p class="error">The campaign failed: ${escapeHtml(p.error)}</p>`);
    if (result) {
      const files = result.files || {};
      const links = Object.entries(files).map(([name, url]) => `<a href="${escapeHtml(url)}" target="_blank">${name}</a>`).join(" · ");
      const t = result.totals || {};
      parts.push(`<p><b>Report:</b> ${links || "none was built"}</p>`);
      parts.push(`<p>${t.runs_done} runs done, ${t.runs_skipped} already complete, ${(t.failures || []).length} failed; ` +
        `${num(t.device_s, 1)} s of device time in ${num(t.wall_s, 1)} s; ${t.samples} samples, ${t.lost_samples} lost</p>`);
      const card = result.scorecard || {};
      if (card.error) parts.push(`<p class="error">${escapeHtml(card.error)}</p>`);
      if (card.counts) {
        parts.push(`<h3 id="cp-score">Scorecard: ${card.counts.passed} of ${card.counts.total} figures of the paper within target</h3>`);
        const rows = (card.checks || []).map((c) => `<tr><td>${escapeHtml(c.section)}</td><td>${escapeHtml(c.name)}</td>` +
          `<td>${escapeHtml(figure(c.ours))}</td><td>${escapeHtml(figure(c.paper))}</td><td>${escapeHtml(String(c.target ?? ""))}</td>` +
          `<td class="${c.passed ? "pass" : "miss"}">${c.passed ? "pass" : "MISS"}</td><td>${escapeHtml(c.note || "")}</td></tr>`).join("");
        parts.push(`<div id="cp-checks-box"><table id="cp-checks"><thead><tr><th>section</th><th>figure</th><th>ours</th><th>paper</th>` +
          `<th>target</th><th>verdict</th><th>why</th></tr></thead><tbody>${rows}</tbody></table></div>`);
      }
    }
    box.innerHTML = parts.join("");
  }

  summary() {
    const p = this.panel;
    return p ? { state: p.state, total: p.total, counts: p.counts, current: p.current, result: p.result,
      runs: p.runs.map((r) => ({ key: r.key, state: r.state, verdict: r.verdict, summary: r.summary, figures: r.figures })),
      head: $("cp-head").textContent, heads: this.heads.slice(), log: p.log.map((e) => e.text), step: p.step } : null;
  }
}
