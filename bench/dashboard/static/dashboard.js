// The dashboard page: one websocket (bench/dashboard/protocol.py says what travels on it), a tile per
// board drawn with uPlot at a fixed rate whatever the telemetry rate, and the runs viewer.
"use strict";
(() => {
  const PX_PER_BUCKET = 2;
  const TEXT_MS = 200;            // a tile's numbers are rewritten 5 times a second (layout costs more than a plot)
  const MIN_DRAW_MS = 12;         // at most one redraw per display frame (60 Hz), however fast data comes
  const RECONNECT_MIN_MS = 300;
  const RECONNECT_MAX_MS = 5000;
  const LATENCY_KEPT = 200000;    // tick-to-screen stamps kept for a benchmark to drain
  const MODES = ["idle", "open_loop", "position", "force", "compliance", "excitation"];
  const MM_MODES = new Set([2, 4]);   // the setpoint is a position (mm)
  const N_MODES = new Set([3]);       // the setpoint is a force (N)
  const GAP_COLORS = { link: "rgba(214,39,40,0.28)", dropped: "rgba(214,39,40,0.28)",
                       unrecorded: "rgba(255,127,14,0.35)", unavailable: "rgba(148,103,189,0.35)" };
  // bucket fields (bench/dashboard/decimate.py BUCKET_FIELDS) and raw sample fields
  const B = { k: 0, n: 1, pmin: 2, pmax: 3, fmin: 4, fmax: 5, wmin: 6, wmax: 7, sp: 8, mode: 9 };
  const R = { tick: 0, rx: 1, pos: 2, force: 3, pwm: 4, sp: 5, mode: 6, status: 7, faults: 8 };

  const $ = (id) => document.getElementById(id);
  const now = () => performance.timeOrigin + performance.now();

  function newTabId() {
    const bytes = new Uint8Array(9);
    crypto.getRandomValues(bytes);
    return Array.from(bytes, (b) => b.toString(16).padStart(2, "0")).join("");
  }
  let tab = sessionStorage.getItem("pneumo-dashboard-tab");
  if (!tab) { tab = newTabId(); sessionStorage.setItem("pneumo-dashboard-tab", tab); }

  const state = {
    ws: null, connected: false, epoch: null, welcome: null, reconnects: 0, holdUntil: 0,
    backoff: RECONNECT_MIN_MS, view: { window_s: 30, width_px: 200 }, tickS: 0.01, bt: 1,
    commands: new Set(), draws: 0, drawMs: 0, fps: 0, nextId: 1, replies: new Map(), framesIn: 0,
  };
  const tiles = new Map();

  // Per sample drawn: the host's receive stamp, when the server built the frame that carried it, when the
  // page received that frame and when the sample was drawn (Unix ms, one clock).
  const STAMPS = ["rx", "sent", "recv", "draw"];
  const latency = {
    cols: STAMPS.map(() => new Float64Array(LATENCY_KEPT)), n: 0, dropped: 0,
    push(rx, sent, recv, drawn) {
      if (this.n >= LATENCY_KEPT) { this.dropped++; return; }
      const c = this.cols, i = this.n++;
      c[0][i] = rx; c[1][i] = sent; c[2][i] = recv; c[3][i] = drawn;
    },
    drain() {
      const out = { dropped: this.dropped };
      STAMPS.forEach((name, j) => { out[name] = Array.from(this.cols[j].subarray(0, this.n)); });
      this.n = 0; this.dropped = 0;
      return out;
    },
  };

  // --- one board ---------------------------------------------------------------------------------------
  class Tile {
    constructor(key) {
      this.key = key;
      this.segment = -1;
      this.buckets = new Map();     // k -> bucket row
      this.completeUpTo = 0;        // buckets below this index are complete
      this.tail = [];               // raw samples not yet inside a complete bucket
      this.gaps = [];
      this.lastTick = null;
      this.bstate = null;
      this.pending = [];            // rx stamps of raw samples received since the last draw
      this.dirty = false;
      this.stats = { raw: 0, drawn: 0, filled: 0, gaps: 0, resets: 0,
                     lost: { link: 0, dropped: 0, unrecorded: 0, unavailable: 0 } };
      this.lastReply = null;
      this.build();
    }

    build() {
      const el = document.createElement("section");
      el.className = "tile";
      el.dataset.key = this.key;
      el.innerHTML = `<div class="tile-head"><span class="name"></span><span class="mode"></span></div>
        <div class="readout"></div><div class="chart"></div>
        <div class="legend"><i style="background:#1f77b4"></i>position<i style="background:#1f77b4;opacity:.5"></i>setpoint
        <i style="background:#d62728"></i>force<i style="background:#d62728;opacity:.5"></i>setpoint
        <i style="background:#999"></i>PWM</div>
        <div class="health"></div><div class="lease"></div><div class="commands" hidden></div>
        <div class="cmd-status"></div>`;
      el.querySelector(".name").textContent = this.key;
      this.el = el;
      $("grid").appendChild(el);
      $("empty").hidden = true;
      const box = el.querySelector(".chart");
      const width = Math.max(200, Math.floor(box.clientWidth || 380));
      this.width = width;
      const tile = this;
      this.plot = new uPlot({
        width, height: 170, legend: { show: false }, cursor: { show: false },
        scales: { x: { time: false, range: () => tile.xRange() }, mm: { auto: true }, N: { auto: true },
                  pwm: { auto: false, range: [-260, 260] } },
        axes: [{ size: 28 }, { scale: "mm", size: 46, label: "mm", labelSize: 12 },
               { scale: "N", side: 1, size: 46, label: "N", labelSize: 12, grid: { show: false } }],
        series: [
          {},
          { scale: "mm", stroke: "#1f77b4", width: 1.25 },
          { scale: "mm", stroke: "rgba(31,119,180,0.55)", width: 1, dash: [5, 4] },
          { scale: "N", stroke: "#d62728", width: 1 },
          { scale: "N", stroke: "rgba(214,39,40,0.55)", width: 1, dash: [5, 4] },
          { scale: "pwm", stroke: "rgba(120,120,120,0.45)", width: 1 },
        ],
        hooks: { draw: [(u) => tile.afterDraw(u)] },
      }, [[], [], [], [], [], []], box);
      this.renderCommands();
    }

    xRange() {
      const end = (this.lastTick ?? 0) * state.tickS;
      return [end - state.view.window_s, end];
    }

    clear() {
      this.buckets.clear();
      this.completeUpTo = 0;
      this.tail = [];
      this.gaps = [];
      this.pending = [];
      this.stats.resets++;
    }

    ingest(b, sent, recv) {
      if (b.reset) this.clear();
      this.segment = b.segment;
      if (b.buckets) this.addBuckets(b.buckets, false);
      if (b.raw) {
        for (const row of b.raw) {
          if (this.lastTick !== null && row[R.tick] <= this.lastTick && !b.reset) continue;
          this.tail.push(row);
          this.lastTick = row[R.tick];
          this.pending.push(row[R.rx], sent, recv);
          this.stats.raw++;
        }
        this.pruneTail();
      }
      if (b.gaps) for (const g of b.gaps) this.addGap(g);
      if (b.state) {
        this.bstate = b.state;
        if (this.lastTick === null || b.state.tick > this.lastTick) this.lastTick = b.state.tick;
      }
      this.dirty = true;
    }

    addBuckets(rows, filled) {
      for (const row of rows) {
        this.buckets.set(row[B.k], row);
        if (row[B.k] + 1 > this.completeUpTo) this.completeUpTo = row[B.k] + 1;
        if (filled) this.stats.filled += row[B.n];
      }
      this.pruneTail();
      this.dirty = true;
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

    data() {
      const bt = state.bt, tickS = state.tickS;
      const [x0] = this.xRange();
      const firstK = Math.floor(x0 / tickS / bt);
      for (const k of this.buckets.keys()) if (k < firstK - 2) this.buckets.delete(k);
      this.gaps = this.gaps.filter((g) => (g[1] + 1) * tickS >= x0);
      const x = [], pos = [], psp = [], force = [], fsp = [], pwm = [];
      for (let k = firstK; k < this.completeUpTo; k++) {
        const row = this.buckets.get(k);
        const t = k * bt * tickS;
        if (!row) { x.push(t); pos.push(null); psp.push(null); force.push(null); fsp.push(null); pwm.push(null); continue; }
        const mode = row[B.mode], sp = row[B.sp];
        x.push(t, t + (bt * tickS) / 2);
        pos.push(row[B.pmin], row[B.pmax]);
        force.push(row[B.fmin], row[B.fmax]);
        pwm.push(row[B.wmin], row[B.wmax]);
        const ps = MM_MODES.has(mode) ? sp : null, fs = N_MODES.has(mode) ? sp : null;
        psp.push(ps, ps); fsp.push(fs, fs);
      }
      let prev = null;
      for (const row of this.tail) {
        const t = row[R.tick];
        if (prev !== null && t - prev > (this.bstate?.period_ticks ?? 1)) {  // a gap inside the live edge
          x.push((prev + 1) * tickS); pos.push(null); psp.push(null); force.push(null); fsp.push(null); pwm.push(null);
        }
        prev = t;
        x.push(t * tickS);
        pos.push(row[R.pos]); force.push(row[R.force]); pwm.push(row[R.pwm]);
        const mode = row[R.mode];
        psp.push(MM_MODES.has(mode) ? row[R.sp] : null);
        fsp.push(N_MODES.has(mode) ? row[R.sp] : null);
      }
      return [x, pos, psp, force, fsp, pwm];
    }

    draw(connected) {
      const s = this.bstate;
      const stale = !connected || !s || s.stale || s.bench_online === false;
      this.el.classList.toggle("stale", stale);
      if (!this.dirty) return false;
      this.dirty = false;
      const t = performance.now();
      if (t - (this.textAt || 0) >= TEXT_MS) { this.textAt = t; this.renderText(); }
      this.drawing = this.pending;
      this.pending = [];
      this.plot.setData(this.data());
      return true;
    }

    afterDraw(u) {
      const ctx = u.ctx, top = u.bbox.top, height = u.bbox.height;
      for (const g of this.gaps) {
        const a = u.valToPos(g[0] * state.tickS, "x", true);
        const b = u.valToPos((g[1] + 1) * state.tickS, "x", true);
        ctx.fillStyle = GAP_COLORS[g[3]] || GAP_COLORS.link;
        ctx.fillRect(Math.min(a, b - 2), top, Math.max(2, b - a), height);
      }
      const drawing = this.drawing;
      if (drawing && drawing.length) {
        const t = now();
        for (let i = 0; i < drawing.length; i += 3) latency.push(drawing[i], drawing[i + 1], drawing[i + 2], t);
        this.stats.drawn += drawing.length / 3;
        this.drawing = null;
      }
    }

    renderText() {
      const s = this.bstate;
      if (!s) return;
      this.el.querySelector(".mode").textContent = s.mode;
      const faults = s.fault_names && s.fault_names.length ? ` <span class="faults">${s.fault_names.join(" ")}</span>` : "";
      this.el.querySelector(".readout").innerHTML =
        `x ${s.position_mm.toFixed(2)} mm · F ${s.force_n.toFixed(1)} N · PWM ${s.pwm} · sp ${s.setpoint}${faults}`;
      this.el.classList.toggle("fault", s.faults !== 0);
      const lost = this.stats.lost;
      const total = lost.link + lost.dropped + lost.unrecorded + lost.unavailable;
      const bad = total ? ' class="bad"' : "";
      this.el.querySelector(".health").innerHTML =
        `samples ${s.samples} · <span${bad}>lost ${total}</span> (link ${lost.link}, dropped ${lost.dropped}, ` +
        `unrecorded ${lost.unrecorded + lost.unavailable}) · gaps ${this.stats.gaps} · ${(s.age_s * 1000).toFixed(0)} ms ago`;
      let lease = "";
      if (s.holder) lease = s.holder === tab ? "lease: this tab (renewing)" : `lease: tab ${s.holder}`;
      else if (s.lease === "lapsed") lease = "lease lapsed: board put idle";
      this.el.querySelector(".lease").textContent = lease;
    }

    renderCommands() {
      const box = this.el.querySelector(".commands");
      const enabled = state.commands.has(this.key);
      box.hidden = !enabled;
      if (!enabled || box.childElementCount) return;
      box.innerHTML = `<select class="cmd-mode">${MODES.map((m) => `<option>${m}</option>`).join("")}</select>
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
      return { key: this.key, segment: this.segment, lastTick: this.lastTick, stats: structuredClone(this.stats),
               state: this.bstate, gaps: this.gaps.slice(), buckets: this.buckets.size, tail: this.tail.length,
               lastReply: this.lastReply, stale: this.el.classList.contains("stale") };
    }
  }

  function tileFor(key) {
    let tile = tiles.get(key);
    if (!tile) { tile = new Tile(key); tiles.set(key, tile); maybeResize(tile); }
    return tile;
  }

  function maybeResize(tile) {
    // one bucket per PX_PER_BUCKET pixels: a min/max pair that narrow is still every peak, at half the points
    const width = Math.floor(tile.el.querySelector(".chart").clientWidth / PX_PER_BUCKET);
    if (width > 0 && Math.abs(width - state.view.width_px) / state.view.width_px > 0.1) {
      state.view.width_px = width;
      sendView();
    }
  }

  // --- the websocket -----------------------------------------------------------------------------------
  function connect() {
    const scheme = location.protocol === "https:" ? "wss" : "ws";
    const ws = new WebSocket(`${scheme}://${location.host}/ws`);
    state.ws = ws;
    ws.onopen = () => {
      const cursors = {};
      for (const [key, t] of tiles) if (t.lastTick !== null) cursors[key] = { tick: t.lastTick, segment: t.segment };
      ws.send(JSON.stringify({ type: "hello", tab, epoch: state.epoch, view: state.view, cursors, acks: true }));
    };
    ws.onmessage = (event) => handle(JSON.parse(event.data));
    ws.onclose = () => {
      if (state.ws !== ws) return;
      state.connected = false;
      setConn(false);
      const wait = Math.max(state.backoff, state.holdUntil - Date.now());
      state.backoff = Math.min(RECONNECT_MAX_MS, state.backoff * 2);
      setTimeout(() => { state.reconnects++; connect(); }, wait);
    };
  }

  function send(message) {
    if (state.ws && state.ws.readyState === WebSocket.OPEN) { state.ws.send(JSON.stringify(message)); return true; }
    return false;
  }

  function sendView() {
    for (const t of tiles.values()) { t.clear(); t.lastTick = null; }
    send({ type: "view", window_s: state.view.window_s, width_px: state.view.width_px });
  }

  function sendCommand(board, command, args) {
    const id = state.nextId++;
    return new Promise((resolve) => {
      state.replies.set(id, resolve);
      if (!send({ type: "command", id, board, command, args })) {
        state.replies.delete(id);
        resolve({ ok: false, error: { code: "NOT_CONNECTED", message: "the dashboard is not connected" } });
      }
    });
  }

  function setConn(up) {
    const el = $("conn");
    el.textContent = up ? "live" : "reconnecting";
    el.className = `conn ${up ? "up" : "down"}`;
  }

  function handle(msg) {
    if (msg.type === "welcome") {
      state.welcome = msg;
      state.connected = true;
      state.backoff = RECONNECT_MIN_MS;
      state.epoch = msg.epoch;
      state.tickS = msg.tick_s;
      state.bt = msg.bucket_ticks;
      state.commands = new Set(msg.commands.enabled);
      $("title").textContent = msg.title;
      $("stop-all").hidden = state.commands.size === 0;
      if (msg.runs_path && !$("runs-path").value) $("runs-path").value = msg.runs_path;
      for (const t of tiles.values()) t.renderCommands();
      setConn(true);
    } else if (msg.type === "frame") {
      state.framesIn++;
      state.bt = msg.bucket_ticks;
      const recv = now();
      for (const [key, b] of Object.entries(msg.boards)) tileFor(key).ingest(b, msg.time_ms, recv);
      if (msg.events && msg.events.length) {
        const e = msg.events[msg.events.length - 1];
        $("event").textContent = [e.event, e.campaign, e.experiment, e.run, e.error].filter(Boolean).join(" · ");
      }
      const st = msg.status || {};
      $("status").textContent = [st.source, st.error].filter(Boolean).join(" · ");
      send({ type: "ack", seq: msg.seq });
    } else if (msg.type === "fill") {
      const tile = tiles.get(msg.key);
      if (tile && tile.segment === msg.segment && msg.bucket_ticks === state.bt) tile.addBuckets(msg.buckets, true);
    } else if (msg.type === "reply") {
      const resolve = state.replies.get(msg.id);
      state.replies.delete(msg.id);
      if (resolve) resolve(msg);
    } else if (msg.type === "error") {
      console.warn("dashboard server:", msg.message);
    }
  }

  // --- the redraw: decoupled from the input rate ------------------------------------------------------
  // Samples only accumulate as they arrive; tiles are redrawn on the next animation frame after a server
  // frame (20 per second whatever the telemetry rate), each tile once, so a burst of input never costs more
  // draws and a slow draw never queues any.
  let lastDraw = 0, fpsCount = 0, fpsSince = performance.now();
  function frame(ts) {
    requestAnimationFrame(frame);
    if (ts - lastDraw < MIN_DRAW_MS) return;
    let drew = 0;
    const t0 = performance.now();
    for (const tile of tiles.values()) if (tile.draw(state.connected)) drew++;
    if (drew) { lastDraw = ts; state.drawMs += performance.now() - t0; state.draws += drew; fpsCount += drew; }
    if (ts - fpsSince >= 1000) {
      // the page's frame rate: how often a tile is redrawn, per tile
      state.fps = (fpsCount * 1000) / (ts - fpsSince) / Math.max(1, tiles.size);
      fpsCount = 0; fpsSince = ts;
      $("fps").textContent = `${state.fps.toFixed(0)} fps`;
    }
  }
  requestAnimationFrame(frame);

  setInterval(() => { if (state.commands.size) send({ type: "renew" }); }, 1000);

  let resizeTimer = null;
  window.addEventListener("resize", () => {
    clearTimeout(resizeTimer);
    resizeTimer = setTimeout(() => {
      for (const t of tiles.values()) {
        const width = Math.floor(t.el.querySelector(".chart").clientWidth);
        if (width > 0 && width !== t.width) { t.width = width; t.plot.setSize({ width, height: 170 }); t.dirty = true; }
      }
      const first = tiles.values().next().value;
      if (first) maybeResize(first);
    }, 200);
  });

  $("window").onchange = (e) => { state.view.window_s = Number(e.target.value); sendView(); };
  $("stop-all").onclick = () => sendCommand("*", "stop_all", {});

  // --- the runs viewer ---------------------------------------------------------------------------------
  const runs = { list: [], a: null, b: null, plot: null, last: null };

  function showPage(live) {
    $("live").hidden = !live; $("runs").hidden = live;
    $("show-live").classList.toggle("active", live); $("show-runs").classList.toggle("active", !live);
  }
  $("show-live").onclick = () => showPage(true);
  $("show-runs").onclick = () => { showPage(false); if (!runs.list.length && $("runs-path").value) openRuns(); };

  async function getJson(url) {
    const response = await fetch(url, { credentials: "same-origin" });
    const body = await response.json();
    if (!response.ok) throw new Error(body.error || response.statusText);
    return body;
  }

  async function openRuns() {
    $("runs-error").textContent = "";
    try {
      const body = await getJson(`/api/runs?path=${encodeURIComponent($("runs-path").value)}`);
      runs.list = body.runs;
      const tbody = $("runs-table").querySelector("tbody");
      tbody.innerHTML = "";
      body.runs.forEach((r, i) => {
        const tr = document.createElement("tr");
        tr.innerHTML = `<td><input type="radio" name="run-a" value="${i}"></td>
          <td><input type="radio" name="run-b" value="${i}"></td><td></td><td></td><td></td><td></td><td></td>`;
        [r.label, r.experiment, r.status, r.boards.join(" "), String(r.samples)]
          .forEach((text, j) => { tr.children[j + 2].textContent = text; });
        tbody.appendChild(tr);
      });
      tbody.querySelectorAll("input").forEach((input) => { input.onchange = plotRuns; });
      const bad = body.unreadable || [];
      if (bad.length) $("runs-error").textContent = `not readable, left out: ${bad.map((b) => b.error).join("; ")}`;
      return body;
    } catch (err) {
      $("runs-error").textContent = String(err.message || err);
      throw err;
    }
  }
  $("runs-form").onsubmit = (e) => { e.preventDefault(); openRuns().catch(() => {}); };

  function selected(name) {
    const input = document.querySelector(`input[name="${name}"]:checked`);
    return input ? runs.list[Number(input.value)] : null;
  }

  async function plotRuns() {
    const a = selected("run-a"), b = selected("run-b");
    if (!a) return null;
    const boardSel = $("runs-board");
    if (!boardSel.options.length || ![...boardSel.options].some((o) => a.boards.includes(o.value))) {
      boardSel.innerHTML = a.boards.map((x) => `<option>${x}</option>`).join("");
    }
    const board = boardSel.value;
    const query = (r) => `/api/run?db=${encodeURIComponent(r.db)}&run=${r.run_id}&board=${encodeURIComponent(board)}`;
    const ra = await getJson(query(a));
    const rb = b && b !== a ? await getJson(query(b)) : null;
    const tables = [[ra.time_s, ra.signals.position_mm, ra.signals.force_n, ra.signals.setpoint]];
    if (rb) tables.push([rb.time_s, rb.signals.position_mm, rb.signals.force_n, rb.signals.setpoint]);
    const data = tables.length > 1 ? uPlot.join(tables) : tables[0];
    const series = [{ label: "time s" },
      { label: `${ra.label} position mm`, scale: "mm", stroke: "#1f77b4", width: 1.5 },
      { label: `${ra.label} force N`, scale: "N", stroke: "#d62728", width: 1.2 },
      { label: `${ra.label} setpoint`, scale: "mm", stroke: "#555", dash: [5, 4] }];
    if (rb) series.push(
      { label: `${rb.label} position mm`, scale: "mm", stroke: "#2ca02c", width: 1.5, dash: [2, 2] },
      { label: `${rb.label} force N`, scale: "N", stroke: "#ff7f0e", width: 1.2, dash: [2, 2] },
      { label: `${rb.label} setpoint`, scale: "mm", stroke: "#999", dash: [5, 4] });
    if (runs.plot) runs.plot.destroy();
    const box = $("runs-chart");
    box.innerHTML = "";
    runs.plot = new uPlot({
      width: Math.max(500, box.clientWidth - 4), height: 420, title: rb ? `${ra.label} vs ${rb.label}` : ra.label,
      scales: { x: { time: false } },
      axes: [{ label: "time (s)" }, { scale: "mm", label: "position (mm)" },
             { scale: "N", side: 1, label: "force (N)", grid: { show: false } }],
      series,
    }, data, box);
    runs.last = { a: ra, b: rb, board };
    $("runs-png").disabled = false;
    $("runs-info").textContent = `${ra.samples} samples${ra.decimated ? " (decimated min/max)" : ""}` +
      (rb ? `; ${rb.samples} samples` : "");
    return runs.last;
  }
  $("runs-board").onchange = plotRuns;

  function exportPng() {
    const u = runs.plot;
    if (!u) return null;
    const src = u.ctx.canvas;
    const legend = [...u.root.querySelectorAll(".u-legend .u-series")].map((row) => row.textContent.trim()).filter(Boolean);
    const pad = 40, lineH = 18;
    const out = document.createElement("canvas");
    out.width = src.width; out.height = src.height + pad + legend.length * lineH + 10;
    const ctx = out.getContext("2d");
    ctx.fillStyle = "#fff"; ctx.fillRect(0, 0, out.width, out.height);
    ctx.fillStyle = "#111"; ctx.font = "16px sans-serif";
    ctx.fillText(u.root.querySelector(".u-title")?.textContent || "run", 10, 26);
    ctx.drawImage(src, 0, pad);
    ctx.font = "13px sans-serif";
    legend.forEach((text, i) => ctx.fillText(text, 10, src.height + pad + 16 + i * lineH));
    return out.toDataURL("image/png");
  }
  $("runs-png").onclick = () => {
    const url = exportPng();
    if (!url) return;
    const a = document.createElement("a");
    a.href = url; a.download = `${(runs.last?.a.label || "run").replace(/[^A-Za-z0-9._-]+/g, "_")}.png`;
    document.body.appendChild(a); a.click(); a.remove();
  };

  // --- what tests and benchmarks read --------------------------------------------------------------------
  window.dashboard = {
    tab,
    keys: () => [...tiles.keys()],
    tile: (key) => tiles.get(key)?.summary() ?? null,
    coverage: (key, from, to) => tiles.get(key)?.coverage(from, to) ?? null,
    command: (key, name, args) => (tiles.get(key) ? tiles.get(key).command(name, args) : sendCommand(key, name, args)),
    connection: () => ({ connected: state.connected, epoch: state.epoch, reconnects: state.reconnects,
                         framesIn: state.framesIn, bucket_ticks: state.bt, view: { ...state.view } }),
    fps: () => state.fps,
    draws: () => state.draws,
    drawMs: () => state.drawMs,
    latency: () => latency.drain(),
    // Cut the websocket as a network failure would, and keep it down for holdMs.
    dropSocket(holdMs) {
      state.holdUntil = Date.now() + holdMs;
      if (state.ws) state.ws.close();
    },
    runs: { open: (path) => { $("runs-path").value = path; return openRuns(); }, plot: plotRuns, exportPng, show: showPage },
  };
  connect();
})();
