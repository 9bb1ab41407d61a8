// What every part of the page shares: the websocket to the server (bench/dashboard/protocol.py says what
// travels on it), the tables the server explains the boards with, number formats, and the draw stamps a
// benchmark reads.

export const $ = (id) => document.getElementById(id);
export const now = () => performance.timeOrigin + performance.now();

const RECONNECT_MIN_MS = 300;
const RECONNECT_MAX_MS = 5000;
const LATENCY_KEPT = 400000;

function newTabId() {
  const bytes = new Uint8Array(9);
  crypto.getRandomValues(bytes);
  return Array.from(bytes, (b) => b.toString(16).padStart(2, "0")).join("");
}

export const tab = (() => {
  let id = sessionStorage.getItem("pneumo-dashboard-tab");
  if (!id) { id = newTabId(); sessionStorage.setItem("pneumo-dashboard-tab", id); }
  return id;
})();

export const state = {
  ws: null, connected: false, epoch: null, welcome: null, reconnects: 0, holdUntil: 0,
  backoff: RECONNECT_MIN_MS, view: { window_s: 30, width_px: 200 }, tickS: 0.01, bt: 1,
  commands: new Set(), nextId: 1, replies: new Map(), framesIn: 0,
  modes: {}, faults: {}, statusBits: {},
  fields: [],               // the sample fields of the welcome's record descriptor (name, type, unit, doc)
  serverSkewMs: 0,          // local clock minus the server's, from each frame's time_ms
  downSince: null,          // when this page lost the server (local ms), null while connected
  nextTryAt: null,
  link: { state: "up" },    // the server's link to its boards
};

// Column indexes of a raw row and of a bucket by field name, as the welcome lists them (refilled on each).
export const RAW = {};
export const BUCKET = {};

function indexColumns(target, names) {
  for (const key of Object.keys(target)) delete target[key];
  names.forEach((name, i) => { target[name] = i; });
}

// --- numbers ---------------------------------------------------------------------------------------------
export function num(value, digits = 2) {
  if (value === null || value === undefined || Number.isNaN(value)) return "n/a";
  if (!Number.isFinite(value)) return "never";
  return Number(value).toFixed(digits);
}

export function duration(seconds) {
  if (seconds === null || seconds === undefined || !Number.isFinite(seconds)) return "n/a";
  if (seconds < 1) return `${Math.round(seconds * 1000)} ms`;
  if (seconds < 120) return `${seconds.toFixed(1)} s`;
  if (seconds < 7200) return `${(seconds / 60).toFixed(1)} min`;
  return `${(seconds / 3600).toFixed(1)} h`;
}

export function clock(unixMs) {
  return new Date(unixMs).toLocaleTimeString([], { hour12: false });
}

export function escapeHtml(text) {
  return String(text).replace(/[&<>"']/g, (c) => ({ "&": "&amp;", "<": "&lt;", ">": "&gt;", '"': "&quot;", "'": "&#39;" }[c]));
}

export function modeInfo(code) {
  return state.modes[String(code)] || { name: `mode ${code}`, setpoint_unit: "PWM", setpoint_label: "setpoint", doc: "" };
}

export function faultInfo(bits) {
  return Object.entries(state.faults).filter(([bit]) => bits & Number(bit)).map(([, f]) => f);
}

// The server's clock, as this page best knows it (frames carry the server's time).
export const serverNow = () => now() - state.serverSkewMs;

// --- draw stamps for the benchmark ------------------------------------------------------------------------
// Per sample drawn: which tile (its index), its timeline tick, the host's receive stamp, when the server built
// the frame that carried it, when the page received that frame, and when the sample was drawn (Unix ms).
const STAMPS = ["tile", "tick", "rx", "sent", "recv", "draw"];
export const latency = {
  cols: STAMPS.map(() => new Float64Array(LATENCY_KEPT)), n: 0, dropped: 0,
  push(tile, tick, rx, sent, recv, drawn) {
    if (this.n >= LATENCY_KEPT) { this.dropped++; return; }
    const c = this.cols, i = this.n++;
    c[0][i] = tile; c[1][i] = tick; c[2][i] = rx; c[3][i] = sent; c[4][i] = recv; c[5][i] = drawn;
  },
  drain() {
    const out = { dropped: this.dropped };
    STAMPS.forEach((name, j) => { out[name] = Array.from(this.cols[j].subarray(0, this.n)); });
    this.n = 0; this.dropped = 0;
    return out;
  },
};

// --- the websocket ----------------------------------------------------------------------------------------
// handlers: { hello() -> cursors, message(msg), opened(), closed() }
let handlers = null;

export function connect(h) {
  handlers = h;
  open();
}

function open() {
  const scheme = location.protocol === "https:" ? "wss" : "ws";
  const ws = new WebSocket(`${scheme}://${location.host}/ws`);
  state.ws = ws;
  ws.onopen = () => {
    ws.send(JSON.stringify({ type: "hello", tab, epoch: state.epoch, view: state.view, cursors: handlers.hello(), acks: true }));
  };
  ws.onmessage = (event) => {
    const msg = JSON.parse(event.data);
    if (msg.type === "welcome") welcome(msg);
    else if (msg.type === "frame") {
      state.framesIn++;
      state.bt = msg.bucket_ticks;
      state.serverSkewMs = now() - msg.time_ms;
      state.link = msg.link || { state: "up" };
    } else if (msg.type === "reply") {
      const resolve = state.replies.get(msg.id);
      state.replies.delete(msg.id);
      if (resolve) resolve(msg);
      return;
    } else if (msg.type === "error") {
      console.warn("dashboard server:", msg.message);
      return;
    }
    handlers.message(msg);
    if (msg.type === "frame") send({ type: "ack", seq: msg.seq });
  };
  ws.onclose = () => {
    if (state.ws !== ws) return;
    if (state.connected || state.downSince === null) state.downSince = now();
    state.connected = false;
    const wait = Math.max(state.backoff, state.holdUntil - Date.now());
    state.backoff = Math.min(RECONNECT_MAX_MS, state.backoff * 2);
    state.nextTryAt = now() + wait;
    handlers.closed();
    setTimeout(() => { state.reconnects++; open(); }, wait);
  };
}

function welcome(msg) {
  state.welcome = msg;
  state.connected = true;
  state.downSince = null;
  state.nextTryAt = null;
  state.backoff = RECONNECT_MIN_MS;
  state.epoch = msg.epoch;
  state.tickS = msg.tick_s;
  state.bt = msg.bucket_ticks;
  state.commands = new Set(msg.commands.enabled);
  state.modes = msg.modes || {};
  state.faults = msg.faults || {};
  state.statusBits = msg.status_bits || {};
  state.fields = msg.descriptor.sample;
  indexColumns(RAW, msg.raw_columns);
  indexColumns(BUCKET, msg.bucket_columns);
  if (msg.time_ms) state.serverSkewMs = now() - msg.time_ms;
}

export function send(message) {
  if (state.ws && state.ws.readyState === WebSocket.OPEN) { state.ws.send(JSON.stringify(message)); return true; }
  return false;
}

export function sendView() {
  return send({ type: "view", window_s: state.view.window_s, width_px: state.view.width_px });
}

export function sendCommand(board, command, args) {
  const id = state.nextId++;
  return new Promise((resolve) => {
    state.replies.set(id, resolve);
    if (!send({ type: "command", id, board, command, args })) {
      state.replies.delete(id);
      resolve({ ok: false, error: { code: "NOT_CONNECTED", message: "the dashboard is not connected" } });
    }
  });
}

// Cut the websocket as a network failure would, and keep it down for holdMs (tests).
export function dropSocket(holdMs) {
  state.holdUntil = Date.now() + holdMs;
  if (state.ws) state.ws.close();
}

export async function getJson(url) {
  const response = await fetch(url, { credentials: "same-origin" });
  const body = await response.json();
  if (!response.ok) throw new Error(body.error || response.statusText);
  return body;
}
