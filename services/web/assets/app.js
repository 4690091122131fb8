// The picker web view: one page per tab, fed by the JSON API (/api/v1, docs/web-api.md) and the
// live event stream. Plain DOM, nothing fetched from outside the station.
"use strict";

const $ = (id) => document.getElementById(id);
const api = (path) => fetch("/api/v1/" + path, { cache: "no-store" }).then((r) => r.ok ? r.json() : Promise.reject(r));
const el = (tag, text, cls) => {
  const e = document.createElement(tag);
  if (text !== undefined && text !== null) e.textContent = String(text);
  if (cls) e.className = cls;
  return e;
};
const row = (cells) => {
  const tr = el("tr");
  for (const c of cells) {
    const td = el("td");
    if (c instanceof Node) td.appendChild(c); else td.textContent = c === undefined || c === null ? "" : String(c);
    tr.appendChild(td);
  }
  return tr;
};
const fill = (table, rows) => {
  const body = table.tBodies[0] || table;
  if (!rows.length && table.tHead) {
    const td = el("td", "none", "none");
    td.colSpan = table.tHead.rows[0].cells.length;
    const tr = el("tr");
    tr.appendChild(td);
    rows = [tr];
  }
  body.replaceChildren(...rows);
};
const kv = (table, pairs) => fill(table, pairs.map(([k, v]) => {
  const tr = el("tr");
  tr.appendChild(el("th", k));
  tr.appendChild(el("td", v));
  return tr;
}));
const fixed = (v, n) => (typeof v === "number" ? v.toFixed(n) : "");

// ---- PackML diagram: the standard layout, transitions from the same table as docs/packml.md.
const LAYOUT = {
  Unholding: [1, 0], Held: [2, 0], Holding: [3, 0],
  Idle: [0, 1], Starting: [1, 1], Execute: [2, 1], Completing: [3, 1], Complete: [4, 1],
  Unsuspending: [1, 2], Suspended: [2, 2], Suspending: [3, 2],
  Resetting: [0, 3], Stopped: [1, 3], Stopping: [2, 3],
  Clearing: [0, 4], Aborted: [1, 4], Aborting: [2, 4],
};
const BOX = { w: 118, h: 34, dx: 150, dy: 64, x0: 14, y0: 14 };
const SVG = "http://www.w3.org/2000/svg";
const svg = (tag, attrs) => {
  const e = document.createElementNS(SVG, tag);
  for (const [k, v] of Object.entries(attrs || {})) e.setAttribute(k, v);
  return e;
};
const centre = (name) => {
  const [c, r] = LAYOUT[name];
  return [BOX.x0 + c * BOX.dx + BOX.w / 2, BOX.y0 + r * BOX.dy + BOX.h / 2];
};

function drawPackml(iface) {
  const s = $("packml");
  s.replaceChildren();
  const defs = svg("defs");
  const marker = svg("marker", { id: "arrow", viewBox: "0 0 10 10", refX: 9, refY: 5, markerWidth: 7, markerHeight: 7, orient: "auto-start-reverse" });
  marker.appendChild(svg("path", { d: "M0,0 L10,5 L0,10 z", class: "arrowhead" }));
  defs.appendChild(marker);
  s.appendChild(defs);
  for (const t of iface.transitions) {
    if (t.command === "Stop" || t.command === "Abort") continue;  // from (nearly) everywhere: said below the diagram
    if (!(t.from in LAYOUT) || !(t.to in LAYOUT)) continue;
    const [x1, y1] = centre(t.from), [x2, y2] = centre(t.to);
    // Stop at the box edge: shorten along the line.
    const len = Math.hypot(x2 - x1, y2 - y1) || 1;
    const ux = (x2 - x1) / len, uy = (y2 - y1) / len;
    const edge = (ux, uy) => Math.min(Math.abs(BOX.w / 2 / (ux || 1e-9)), Math.abs(BOX.h / 2 / (uy || 1e-9)));
    const a = edge(ux, uy) + 2;
    const cls = t.command === "state complete" ? "edge sc" : "edge";
    let line;
    if (len > 1.6 * BOX.dx) {
      // A long edge bows out, around the boxes between its ends.
      const [mx, my] = [(x1 + x2) / 2 + uy * 40, (y1 + y2) / 2 - ux * 40];
      line = svg("path", { d: `M${x1 + ux * a},${y1 + uy * a} Q${mx},${my} ${x2 - ux * a},${y2 - uy * a}`, class: cls, fill: "none", "marker-end": "url(#arrow)" });
    } else {
      line = svg("line", { x1: x1 + ux * a, y1: y1 + uy * a, x2: x2 - ux * a, y2: y2 - uy * a, class: cls, "marker-end": "url(#arrow)" });
    }
    const title = svg("title");
    title.textContent = t.from + " -> " + t.to + " on " + t.command;
    line.appendChild(title);
    s.appendChild(line);
  }
  for (const [name, [c, r]] of Object.entries(LAYOUT)) {
    const g = svg("g", { class: "state", "data-state": name });
    g.appendChild(svg("rect", { x: BOX.x0 + c * BOX.dx, y: BOX.y0 + r * BOX.dy, width: BOX.w, height: BOX.h, rx: 6 }));
    const t = svg("text", { x: BOX.x0 + c * BOX.dx + BOX.w / 2, y: BOX.y0 + r * BOX.dy + BOX.h / 2 + 5 });
    t.textContent = name;
    g.appendChild(t);
    s.appendChild(g);
  }
}

function lightState(name) {
  for (const g of document.querySelectorAll("#packml .state")) g.classList.toggle("on", g.dataset.state === name);
}

// ---- Charts of the last 100 cycles.
function chart(id, values, unit) {
  const s = $(id);
  s.replaceChildren();
  const W = 600, H = 120, L = 44, B = 16;
  const max = Math.max(1e-9, ...values) * 1.1;
  s.appendChild(svg("line", { x1: L, y1: H - B, x2: W, y2: H - B, class: "axis" }));
  s.appendChild(svg("line", { x1: L, y1: 4, x2: L, y2: H - B, class: "axis" }));
  for (const f of [0, 0.5, 1]) {
    const y = H - B - f * (H - B - 4);
    const t = svg("text", { x: L - 4, y: y + 4, class: "tick" });
    t.textContent = (f * max).toFixed(unit === "s" ? 1 : 0);
    s.appendChild(t);
  }
  if (!values.length) {
    const t = svg("text", { x: W / 2, y: H / 2, class: "empty" });
    t.textContent = "no cycle yet";
    s.appendChild(t);
    return;
  }
  const step = (W - L - 4) / Math.max(1, values.length - 1);
  const pts = values.map((v, i) => (L + i * step).toFixed(1) + "," + (H - B - (v / max) * (H - B - 4)).toFixed(1));
  s.appendChild(svg("polyline", { points: pts.join(" "), class: "series" }));
}

async function refreshCycles() {
  try {
    const c = (await api("cycles")).cycles;
    chart("chart-cycle", c.map((x) => x.cycle_ms / 1000), "s");
    chart("chart-perception", c.map((x) => x.perception_ms), "ms");
  } catch (e) { /* the next status event tries again */ }
}

// ---- Station status, live.
let last = { cycles: -1, last_scan_id: -1, faults: -1 };
function showStatus(s) {
  $("station-name").textContent = s.station + " (picker " + s.version + ")";
  $("state-name").textContent = s.state.name;
  $("state-code").textContent = s.state.code;
  lightState(s.state.name);
  $("unit-mode").textContent = s.unit_mode.name + " (" + s.unit_mode.code + ")";
  $("stop-reason").textContent = s.stop_reason.code + ": " + s.stop_reason.text;
  $("warning").textContent = s.warning.code + ": " + s.warning.text;
  $("cycle-step").textContent = s.step;
  $("part-id").textContent = s.part_id;
  $("last-fault").textContent = s.last_fault ? s.last_fault.time + " " + s.last_fault.component + ": " + s.last_fault.text : "none";
  $("placed").textContent = s.parts_placed;
  $("failed").textContent = s.parts_failed;
  $("attempts").textContent = s.grasp_attempts;
  $("cycles").textContent = s.cycles;
  $("bins").textContent = s.bins_exchanged;
  $("pushes").textContent = s.pushes;
  $("seen").textContent = s.parts_seen;
  $("cycle-ms").textContent = s.cycles ? (s.cycle_ms / 1000).toFixed(2) + " s" : "";
  $("perception-ms").textContent = s.perception_ms ? s.perception_ms.toFixed(0) + " ms" : "";
  fill($("devices"), s.devices.map((d) => {
    const tr = el("tr");
    tr.appendChild(el("th", d.name));
    tr.appendChild(el("td", (d.ok ? "ok" : "NOT OK") + ", " + d.detail, d.ok ? "ok" : "bad"));
    return tr;
  }));
  document.body.classList.toggle("aborted", s.state.name === "Aborted" || s.state.name === "Aborting");
  // What another page shows is fetched when that page is opened, not at every change.
  if (s.cycles !== last.cycles && current() === "station") refreshCycles();
  if (s.last_scan_id !== last.last_scan_id && s.last_scan_id > 0 && current() === "scan") refreshScan(s.last_scan_id);
  if (s.faults !== last.faults && current() === "diagnostics") refreshDiagnostics();
  last = s;
}

function connect() {
  const link = $("link");
  const es = new EventSource("/api/v1/events");
  es.addEventListener("status", (e) => {
    link.textContent = "live";
    link.className = "link on";
    showStatus(JSON.parse(e.data));
  });
  es.onerror = () => {
    link.textContent = "reconnecting";
    link.className = "link off";
    // The browser retries by itself; a refused stream (503: too many pages) is retried here.
    if (es.readyState === EventSource.CLOSED) setTimeout(connect, 3000);
  };
}

// ---- Last scan.
async function refreshScan(id) {
  let r;
  try { r = await api("scan"); } catch (e) { return; }
  $("scan-id").textContent = "#" + r.id + ", " + r.time + (r.part ? ", part " + r.part : "");
  if (r.has_picture) $("scan-img").src = "/api/v1/scan/picture.png?id=" + (id || r.id);
  if (r.kind === "conveyor") {  // the belt camera's last frame
    const bits = r.bits || [];
    kv($("scan-summary"), [["bits in the frame", bits.length], ["bits tracked", r.tracked], ["vision wall time", fixed(r.wall_ms, 0) + " ms"]]);
    kv($("scan-timing"), []);
    fill($("scan-rejected"), []);
    $("scan-parts").tHead.innerHTML = "<tr><th>#</th><th>class, score</th><th>x, y (mm, belt)</th><th>angle, heading (deg)</th></tr>";
    fill($("scan-parts"), bits.map((b, i) => row([i, b.class + " " + fixed(b.score, 2), b.position_mm.map((v) => v.toFixed(1)).join(", "),
      fixed(b.angle_deg, 1) + ", " + fixed(b.heading_deg, 1)])));
    return;
  }
  const objects = r.objects || [], grasps = r.grasps || [];
  kv($("scan-summary"), [
    ["parts found", objects.length],
    ["grasps", grasps.length],
    ["bin contents", r.bin ? r.bin.contents + ", " + (r.bin.occupied_area_mm2 / 100).toFixed(0) + " cm2 covered, up to " +
      r.bin.heap_height_mm.toFixed(0) + " mm above the floor" : "no bin configured"],
    ["why nothing", r.reason || r.error || ""],
    ["scan wall time", fixed(r.wall_ms, 0) + " ms"],
  ]);
  kv($("scan-timing"), Object.entries(r.timing_ms || {}).map(([k, v]) => [k, fixed(v, 1)]));
  fill($("scan-rejected"), (r.rejected || []).map((x) => row([x.position_mm.map((v) => v.toFixed(1)).join(", "), x.why])));
  fill($("scan-parts"), objects.map((o, i) => {
    const g = grasps.findIndex((x) => x.object === i);
    return row([i, o.position_mm.map((v) => v.toFixed(1)).join(", "), fixed(o.score, 3), fixed(o.fitness, 3),
                fixed(o.rmse_mm, 2), fixed(o.covered, 2), fixed(o.free_space_violation, 2),
                o.outline_disagrees ? "disputed" : "",
                g < 0 ? "none" : (g === 0 ? "first: " : "#" + g + ": ") + grasps[g].name]);
  }));
}

// ---- Diagnostics.
async function refreshDiagnostics() {
  try {
    const s = await api("scans");
    $("scan-folder").textContent = s.folder;
    fill($("scans"), s.scans.map((x) => {
      const pic = el("span");
      if (x.files.includes("annotated.png")) {
        const a = el("a");
        a.href = "/api/v1/scans/" + encodeURIComponent(x.id) + "/annotated.png";
        const img = el("img", null, "thumb");
        img.loading = "lazy";
        img.src = a.href;
        img.alt = x.reason;
        a.appendChild(img);
        pic.appendChild(a);
      }
      const files = el("span");
      for (const f of x.files) {
        const a = el("a", f);
        a.href = "/api/v1/scans/" + encodeURIComponent(x.id) + "/" + f;
        files.appendChild(a);
        files.appendChild(document.createTextNode(" "));
      }
      const dl = el("a", "tar");
      dl.href = "/api/v1/scans/" + encodeURIComponent(x.id) + "/archive.tar";
      return row([x.id, x.reason, pic, files, dl]);
    }));
  } catch (e) { /* shown empty */ }
  try {
    const f = (await api("faults")).faults;
    fill($("faults"), f.map((x) => row([x.time, x.code, x.reason, x.component, x.text])));
  } catch (e) { /* shown empty */ }
}

// ---- Calibration, interface, configuration: read once per visit.
async function refreshCalibration() {
  const c = await api("calibration");
  const pairs = [["source", c.source]];
  for (const k of ["kind", "setup", "method", "rms_px", "rms_rotation_deg", "rms_translation_mm", "rms_mm", "error"])
    if (c[k] !== undefined) pairs.push([k, typeof c[k] === "number" ? c[k].toFixed(3) : c[k]]);
  const k = c.intrinsics;
  pairs.push(["intrinsics", k.width + " x " + k.height + ", fx " + k.fx.toFixed(1) + ", fy " + k.fy.toFixed(1) + ", cx " + k.cx.toFixed(1) + ", cy " + k.cy.toFixed(1)]);
  kv($("calibration"), pairs);
  fill($("base-t-camera"), c.base_T_camera.map((r) => row(r.map((v) => (Math.abs(v) < 5e-4 ? 0 : v).toFixed(3)))));
  const img = $("calibration-img");
  img.hidden = !c.has_report_picture;
  if (c.has_report_picture) img.src = "/api/v1/calibration/report.png";
  $("calibration-report").textContent = c.report || "no report file beside the calibration file";
}

async function refreshInterface() {
  const i = await api("interface");
  fill($("registers"), i.registers.map((r) => row([r.table, r.address, r.size, r.type, r.name, r.meaning, r.range ? r.range.join(" .. ") : ""])));
  fill($("transitions"), i.transitions.map((t) => row([t.from, t.command, t.to])));
  fill($("stop-reasons"), i.stop_reasons.map((r) => row([r.code, r.text])));
  fill($("warnings"), i.warnings.map((r) => row([r.code, r.text])));
}

async function refreshConfiguration() {
  const c = await api("config");
  $("config-file").textContent = c.file;
  fill($("config"), c.entries.map((e) => row([e.line, e.key, e.value, e.meaning || ""])));
}

// ---- Commands.
async function sendCommand(command) {
  const reply = $("command-reply");
  const token = $("token").value;
  sessionStorage.setItem("picker-token", token);
  reply.textContent = command + ": sending";
  try {
    const r = await fetch("/api/v1/command", {
      method: "POST",
      headers: { "Content-Type": "application/json", "Authorization": "Bearer " + token },
      body: JSON.stringify({ command }),
    });
    const j = await r.json();
    reply.textContent = command + ": " + (r.ok ? "accepted" : "refused (" + r.status + "): " + j.error);
    reply.className = "reply " + (r.ok ? "ok" : "bad");
  } catch (e) {
    reply.textContent = command + ": no answer from pickerd";
    reply.className = "reply bad";
  }
}

// ---- Pages.
const PAGES = {
  station: () => refreshCycles(),
  scan: () => refreshScan(),
  diagnostics: refreshDiagnostics,
  calibration: refreshCalibration,
  interface: refreshInterface,
  configuration: refreshConfiguration,
};
const current = () => (location.hash || "#station").slice(1);
function show() {
  const page = current() in PAGES ? current() : "station";
  for (const s of document.querySelectorAll(".page")) s.hidden = s.id !== "page-" + page;
  for (const a of document.querySelectorAll("nav a")) a.classList.toggle("here", a.dataset.page === page);
  Promise.resolve(PAGES[page]()).catch(() => {});
}

window.addEventListener("hashchange", show);
window.addEventListener("DOMContentLoaded", async () => {
  $("token").value = sessionStorage.getItem("picker-token") || "";
  for (const b of document.querySelectorAll("button[data-command]")) b.addEventListener("click", () => sendCommand(b.dataset.command));
  show();
  try { drawPackml(await api("interface")); } catch (e) { /* drawn at the next load */ }
  try { showStatus(await api("status")); } catch (e) { /* the stream brings it */ }
  connect();
});
