// The dashboard page: the websocket's messages to the live tiles, the campaign panel and the runs viewer;
// what tests and benchmarks read is window.dashboard.
import { $, BUCKET, connect, dropSocket, latency, RAW, sendCommand, sendView, state, tab } from "./core.js";
import { CampaignView } from "./campaign.js";
import { Grid } from "./live.js";
import { RunsView } from "./runs.js";

const grid = new Grid();
const campaign = new CampaignView();
const runs = new RunsView();
const REFRESHING = new Set(["experiment_finished", "experiment_failed", "campaign_finished", "campaign_failed"]);

function view() {
  grid.reset();
  sendView();
}
grid.onView = view;

function setConn() {
  const el = $("conn");
  el.textContent = state.connected ? "live" : "server unreachable, reconnecting";
  el.className = `conn ${state.connected ? "up" : "down"}`;
  const link = $("link");
  if (state.connected && state.link.state === "down") {
    link.textContent = `boards unreachable: ${state.link.error || "link lost"}`;
    link.className = "link down";
  } else {
    link.textContent = "";
  }
}

function describeEvent(e) {
  return [e.event, e.campaign, e.experiment, e.run, e.error].filter(Boolean).join(" · ");
}

connect({
  hello: () => grid.cursors(),
  closed: () => setConn(),
  message(msg) {
    if (msg.type === "welcome") {
      $("title").textContent = msg.title;
      $("stop-all").hidden = state.commands.size === 0;
      if (msg.runs_path && !$("runs-path").value) {
        $("runs-path").value = msg.runs_path;
        if (!$("runs").hidden) runs.open().catch(() => {});
      }
      for (const t of grid.tiles.values()) t.renderCommands();
    } else if (msg.type === "frame") {
      const recv = performance.timeOrigin + performance.now();
      for (const [key, b] of Object.entries(msg.boards)) grid.tile(key).ingest(b, msg.time_ms, recv);
      if (msg.events && msg.events.length) {
        $("event").textContent = describeEvent(msg.events[msg.events.length - 1]);
        if (msg.events.some((e) => REFRESHING.has(e.event))) runs.refreshSoon();
      }
      if (msg.panel) campaign.update(msg.panel);
      const st = msg.status || {};
      $("status").textContent = [st.source, st.observing].filter(Boolean).join(" · ");
    } else if (msg.type === "fill") {
      const tile = grid.tiles.get(msg.key);
      if (tile && msg.bucket_ticks === state.bt) tile.addBuckets(msg.buckets, true);
    }
    setConn();
  },
});

function frame(ts) {
  requestAnimationFrame(frame);
  grid.frame(ts);
}
requestAnimationFrame(frame);

setInterval(() => { if (state.commands.size && state.connected) state.ws.send(JSON.stringify({ type: "renew" })); }, 1000);
setInterval(setConn, 500);

let resizeTimer = null;
window.addEventListener("resize", () => {
  clearTimeout(resizeTimer);
  resizeTimer = setTimeout(() => {
    for (const t of grid.tiles.values()) t.resize();
    const first = grid.tiles.values().next().value;
    if (first) grid.maybeResize(first);
  }, 200);
});

$("window").onchange = (e) => { state.view.window_s = Number(e.target.value); view(); };
$("stop-all").onclick = () => sendCommand("*", "stop_all", {});
$("pause-all").onclick = () => {
  const pause = !$("pause-all").classList.contains("active");
  $("pause-all").classList.toggle("active", pause);
  for (const t of grid.tiles.values()) t.setPaused(pause);
};

function showPage(name) {
  for (const page of ["live", "campaign", "runs"]) {
    $(page).hidden = page !== name;
    $(`show-${page}`).classList.toggle("active", page === name);
  }
}
$("show-live").onclick = () => showPage("live");
$("show-campaign").onclick = () => showPage("campaign");
$("show-runs").onclick = () => { showPage("runs"); if (!runs.rows.length && $("runs-path").value) runs.open().catch(() => {}); };

window.dashboard = {
  tab,
  keys: () => [...grid.tiles.keys()],
  tile: (key) => grid.tiles.get(key)?.summary() ?? null,
  tileObject: (key) => grid.tiles.get(key) ?? null,
  columns: () => ({ raw: { ...RAW }, bucket: { ...BUCKET } }),  // the rows' columns by name (the welcome's)
  coverage: (key, from, to) => grid.tiles.get(key)?.coverage(from, to) ?? null,
  command: (key, name, args) => (grid.tiles.get(key) ? grid.tiles.get(key).command(name, args) : sendCommand(key, name, args)),
  connection: () => ({ connected: state.connected, epoch: state.epoch, reconnects: state.reconnects,
    framesIn: state.framesIn, bucket_ticks: state.bt, view: { ...state.view }, link: { ...state.link } }),
  fps: () => grid.fps,
  fpsHistory: () => grid.fpsHistory.slice(),
  draws: () => grid.draws,
  drawMs: () => grid.drawMs,
  latency: () => latency.drain(),
  dropSocket,
  campaign: () => campaign.summary(),
  show: showPage,
  runs: {
    open: (path) => runs.open(path),
    choose: (indexes) => runs.chooseIndex(indexes),
    rows: () => runs.rows.map((r) => ({ id: r.id, label: r.label, board: r.board, db: r.db, run_id: r.run_id, status: r.status })),
    shown: () => runs.filtered().length,
    setRange: (a, b) => runs.setRange([a, b]),
    window: () => runs.window(),
    csvUrls: () => runs.csvUrls(),
    png: () => runs.png(),
    legend: () => (runs.legend ? runs.legend.items().map((s) => s.label) : []),
    info: () => $("runs-info").textContent,
  },
};
