/*
 * The DP console's page: vanilla JavaScript, no framework, no build step, nothing loaded from elsewhere.
 *
 * States arrive over the WebSocket /ws (reconnected when it drops) and are drawn once per animation
 * frame: the plan view (SVG, NED: north up, east right), the thrusters, the allocation, the detector,
 * the alarms and the move's feedback. Commands go over the HTTP API with the session token, which the
 * page gets by POSTing the operator's token (typed, or from the URL fragment #token=...) to /api/session
 * and keeps in memory only; a 401 (the session expired) asks for the token again. Every command's
 * outcome is shown in #outcome, acknowledged or refused with the server's reason.
 *
 * window.dpConsole = {lastState, lastRender: {t, wall_ms}, renders: [{t, stamp_wall_ms, shown_wall_ms}]}:
 * after each render (in requestAnimationFrame, after the DOM update) an entry is pushed, the last 2000
 * kept, so that a benchmark can measure the latency from an odometry message to the page showing it.
 */
(() => {
  "use strict";

  const MAX_RENDERS = 2000;
  // As the server checks them (dp_console.commands): a typo is caught here, before anything is sent.
  const MAX_COORDINATE_M = 1e5;
  const MAX_HEADING_DEG = 360;
  const SVG_NS = "http://www.w3.org/2000/svg";
  const PLAN_SIZE = 560;
  const PLAN_PAD = 26;
  // The vessel is drawn to scale, but never smaller than this many pixels long (then dashed: a symbol).
  const MIN_VESSEL_PX = 18;
  const SEEK_INTERVAL_MS = 100;

  const $ = (id) => document.getElementById(id);
  const dp = { lastState: null, lastRender: null, renders: [] };
  window.dpConsole = dp;

  let session = null;
  let sessionExpiresMs = 0;
  let socket = null;
  let reconnectMs = 500;
  let pingTimer = null;
  let frameQueued = false;
  let pending = null; // the action waiting for #confirm: {text, run}
  let proposal = null; // a set-point proposed on the plan: {n, e, heading_deg}
  let view = null; // the plan's auto-zoom: {cn, ce, half} (m)
  let transform = null; // world -> screen of the last plan drawn
  let sliderDragging = false;
  let lastSeekMs = 0;
  let thrusterNames = "";

  // ------------------------------------------------------------ small helpers

  function setText(el, text) {
    if (el && el.textContent !== text) el.textContent = text;
  }

  function setAttr(el, name, value) {
    if (el && el.getAttribute(name) !== value) el.setAttribute(name, value);
  }

  function fmt(v, digits) {
    return v === null || v === undefined || !Number.isFinite(v) ? "—" : v.toFixed(digits);
  }

  function svg(tag, attrs, parent) {
    const node = document.createElementNS(SVG_NS, tag);
    for (const [k, v] of Object.entries(attrs || {})) node.setAttribute(k, String(v));
    if (parent) parent.appendChild(node);
    return node;
  }

  function html(tag, className, parent, text) {
    const node = document.createElement(tag);
    if (className) node.className = className;
    if (text !== undefined) node.textContent = text;
    if (parent) parent.appendChild(node);
    return node;
  }

  function niceCeil(x) {
    const p = Math.pow(10, Math.floor(Math.log10(x)));
    for (const m of [1, 1.5, 2, 3, 5, 7.5, 10]) if (m * p >= x) return m * p;
    return 10 * p;
  }

  function niceFloor(x) {
    const p = Math.pow(10, Math.floor(Math.log10(x)));
    for (const m of [5, 2, 1]) if (m * p <= x) return m * p;
    return p;
  }

  // Forces of a small vehicle in N, of a ship in kN (the panels are narrow): ``big`` (a limit, the largest
  // value shown beside) chooses, so that the values side by side share their unit. ``unit`` N or N·m.
  function force(v, unit, big) {
    if (v === null || v === undefined || !Number.isFinite(v)) return `— ${unit}`;
    return Math.abs(big) >= 1e4 ? `${(v / 1000).toFixed(1)} k${unit}` : `${v.toFixed(1)} ${unit}`;
  }

  // A time of the state: sim time in seconds, or (a real-time graph's stamps) wall-clock seconds since 1970.
  function when(t) {
    if (!Number.isFinite(t)) return "—";
    if (t < 1e8) return `${t.toFixed(2)} s`;
    const d = new Date(1000 * t);
    return `${d.toLocaleTimeString([], { hour12: false })}.${Math.floor((t % 1) * 10)}`;
  }

  function compass(deg) {
    return ((deg % 360) + 360) % 360;
  }

  // ------------------------------------------------------------ the WebSocket

  function connect() {
    const proto = location.protocol === "https:" ? "wss:" : "ws:";
    const ws = new WebSocket(`${proto}//${location.host}/ws`);
    socket = ws;
    setLink("connecting");
    ws.onopen = () => {
      reconnectMs = 500;
      setLink("open");
      clearInterval(pingTimer);
      pingTimer = setInterval(() => send({ op: "ping" }), 15000);
    };
    ws.onmessage = (event) => {
      let msg;
      try {
        msg = JSON.parse(event.data);
      } catch (err) {
        return;
      }
      if (msg.type === "state") {
        dp.lastState = msg.state;
        schedule();
      }
    };
    ws.onclose = () => {
      clearInterval(pingTimer);
      if (socket !== ws) return;
      socket = null;
      setLink("closed");
      setTimeout(connect, reconnectMs);
      reconnectMs = Math.min(5000, reconnectMs * 2);
    };
  }

  function send(message) {
    if (socket && socket.readyState === WebSocket.OPEN) {
      socket.send(JSON.stringify(message));
      return true;
    }
    return false;
  }

  function setLink(state) {
    const el = $("link");
    setAttr(el, "data-state", state);
    setText(el, { open: "connected", closed: "reconnecting", connecting: "connecting" }[state] || state);
  }

  function schedule() {
    if (frameQueued) return;
    frameQueued = true;
    requestAnimationFrame(frame);
  }

  function frame() {
    frameQueued = false;
    const s = dp.lastState;
    if (!s) return;
    render(s);
    const now = Date.now();
    dp.lastRender = { t: s.t, wall_ms: now };
    dp.renders.push({ t: s.t, stamp_wall_ms: s.stamp_wall_ms, shown_wall_ms: now });
    if (dp.renders.length > MAX_RENDERS) dp.renders.splice(0, dp.renders.length - MAX_RENDERS);
  }

  // ------------------------------------------------------------ rendering

  function render(s) {
    const mode = $("mode");
    setText(mode, s.mode || "?");
    setAttr(mode, "data-mode", s.mode || "");
    setText($("namespace"), s.namespace ? `namespace ${s.namespace}` : "no namespace");
    setText($("vessel-name"), s.vessel ? s.vessel.name : "");
    setText($("pose-t"), fmt(s.t, 3));
    // Live stamps are wall-clock seconds since 1970: the time of day reads better beside them.
    setText($("pose-clock"), Number.isFinite(s.t) && s.t >= 1e8 ? `(${when(s.t)})` : "");
    renderPose(s);
    renderPlan(s);
    renderAllocation(s);
    renderEnvironment(s);
    renderDetector(s);
    renderThrusters(s);
    renderAlarms(s);
    renderGoal(s);
    renderPlayback(s);
  }

  function renderPose(s) {
    const p = s.pose;
    setText($("pose-n"), p ? fmt(p.n, 2) : "—");
    setText($("pose-e"), p ? fmt(p.e, 2) : "—");
    setText($("pose-heading"), p ? fmt(p.heading_deg, 1) : "—");
    for (const key of ["setpoint", "reference"]) {
      const x = s[key];
      setText($(`${key}-n`), x ? fmt(x.n, 2) : "—");
      setText($(`${key}-e`), x ? fmt(x.e, 2) : "—");
      setText($(`${key}-heading`), x ? fmt(x.heading_deg, 1) : "—");
    }
    setText(
      $("velocity"),
      p ? `u ${fmt(p.u, 2)} m/s · v ${fmt(p.v, 2)} m/s · r ${fmt(p.r_deg_s, 2)} °/s` : "u — m/s · v — m/s · r — °/s",
    );
  }

  function bodyToWorld(pose, x, y, scale) {
    const psi = (pose.heading_deg * Math.PI) / 180;
    const c = Math.cos(psi);
    const sn = Math.sin(psi);
    return [pose.n + scale * (c * x - sn * y), pose.e + scale * (sn * x + c * y)];
  }

  function planPoints(s) {
    const pts = [];
    if (s.pose) {
      const outline = (s.vessel && s.vessel.outline) || [];
      for (const [x, y] of outline) pts.push(bodyToWorld(s.pose, x, y, 1));
      pts.push([s.pose.n, s.pose.e]);
    }
    for (const key of ["setpoint", "reference"]) if (s[key]) pts.push([s[key].n, s[key].e]);
    if (proposal) pts.push([proposal.n, proposal.e]);
    for (const [, n, e] of s.trail || []) pts.push([n, e]);
    return pts.filter(([n, e]) => Number.isFinite(n) && Number.isFinite(e));
  }

  // Auto-zoom with hysteresis: the view changes when something leaves it, or when it has become far too
  // large, and then to a round size, so that the picture does not breathe with every step.
  function updateView(s) {
    const pts = planPoints(s);
    if (!pts.length) return;
    let nMin = Infinity;
    let nMax = -Infinity;
    let eMin = Infinity;
    let eMax = -Infinity;
    for (const [n, e] of pts) {
      nMin = Math.min(nMin, n);
      nMax = Math.max(nMax, n);
      eMin = Math.min(eMin, e);
      eMax = Math.max(eMax, e);
    }
    const length = (s.vessel && s.vessel.length_m) || 1;
    const need = Math.max((nMax - nMin) / 2, (eMax - eMin) / 2, 1.5 * length, 2);
    const inside =
      view &&
      nMin >= view.cn - 0.92 * view.half &&
      nMax <= view.cn + 0.92 * view.half &&
      eMin >= view.ce - 0.92 * view.half &&
      eMax <= view.ce + 0.92 * view.half;
    if (inside && need >= 0.3 * view.half) return;
    view = { cn: (nMin + nMax) / 2, ce: (eMin + eMax) / 2, half: niceCeil(need * 1.25) };
  }

  function renderPlan(s) {
    const plan = $("plan");
    updateView(s);
    while (plan.firstChild) plan.removeChild(plan.firstChild);
    svg("rect", { x: 0, y: 0, width: PLAN_SIZE, height: PLAN_SIZE, fill: "transparent" }, plan);
    if (!view) {
      svg("text", { x: 20, y: 30, class: "frame-text" }, plan).textContent = "waiting for the first state…";
      return;
    }
    const k = (PLAN_SIZE / 2 - PLAN_PAD) / view.half;
    const toScreen = (n, e) => [PLAN_SIZE / 2 + (e - view.ce) * k, PLAN_SIZE / 2 - (n - view.cn) * k];
    transform = { k, cn: view.cn, ce: view.ce };

    // The grid, at the scale bar's spacing.
    const step = niceFloor(view.half / 2.5);
    const grid = svg("g", { class: "grid" }, plan);
    const span = view.half * 1.2;
    for (let e = Math.ceil((view.ce - span) / step) * step; e <= view.ce + span; e += step) {
      const [x] = toScreen(0, e);
      svg("line", { x1: x, y1: 0, x2: x, y2: PLAN_SIZE }, grid);
    }
    for (let n = Math.ceil((view.cn - span) / step) * step; n <= view.cn + span; n += step) {
      const [, y] = toScreen(n, 0);
      svg("line", { x1: 0, y1: y, x2: PLAN_SIZE, y2: y }, grid);
    }

    const fence = s.console && s.console.geofence;
    if (fence && fence.length >= 3) {
      svg("polygon", { class: "geofence", points: fence.map(([n, e]) => toScreen(n, e).join(",")).join(" ") }, plan);
    }

    const trail = (s.trail || []).filter(([, n, e]) => Number.isFinite(n) && Number.isFinite(e));
    if (trail.length > 1) {
      svg("polyline", { class: "trail", points: trail.map(([, n, e]) => toScreen(n, e).join(",")).join(" ") }, plan);
    }

    if (s.reference) marker(plan, toScreen, s.reference, "reference", 4);
    if (s.setpoint) marker(plan, toScreen, s.setpoint, "setpoint", 7);
    if (proposal) marker(plan, toScreen, proposal, "proposal", 8);

    if (s.pose && s.vessel && s.vessel.outline && s.vessel.outline.length) {
      const lengthPx = (s.vessel.length_m || 1) * k;
      const scale = lengthPx < MIN_VESSEL_PX ? MIN_VESSEL_PX / lengthPx : 1;
      const points = s.vessel.outline.map(([x, y]) => toScreen(...bodyToWorld(s.pose, x, y, scale)).join(","));
      svg("polygon", { class: scale > 1 ? "vessel symbol" : "vessel", points: points.join(" ") }, plan);
    }

    // North arrow, scale bar, and the current and the wind.
    const north = svg("g", {}, plan);
    svg("path", { class: "north-arrow", d: "M 22 14 L 27 30 L 22 26 L 17 30 Z" }, north);
    svg("text", { class: "north", x: 17, y: 45 }, north).textContent = "N";
    const scale = svg("g", { class: "scale" }, plan);
    const barPx = step * k;
    const y0 = PLAN_SIZE - 16;
    svg("line", { x1: 16, y1: y0, x2: 16 + barPx, y2: y0 }, scale);
    svg("line", { x1: 16, y1: y0 - 4, x2: 16, y2: y0 + 4 }, scale);
    svg("line", { x1: 16 + barPx, y1: y0 - 4, x2: 16 + barPx, y2: y0 + 4 }, scale);
    svg("text", { x: 22 + barPx, y: y0 + 4 }, scale).textContent = `${step} m`;
    const env = s.environment || {};
    if (env.current) arrow(plan, 500, 40, env.current.toward_deg, env.current.speed_mps, "current", `current ${fmt(env.current.speed_mps, 2)} m/s → ${fmt(compass(env.current.toward_deg), 0)}°`);
    if (env.wind) arrow(plan, 500, 110, env.wind.from_deg + 180, env.wind.speed_mps, "wind", `wind ${fmt(env.wind.speed_mps, 1)} m/s from ${fmt(compass(env.wind.from_deg), 0)}°`);
  }

  function marker(parent, toScreen, x, cls, r) {
    const [px, py] = toScreen(x.n, x.e);
    const psi = (x.heading_deg * Math.PI) / 180;
    const g = svg("g", { class: cls }, parent);
    if (cls === "reference") svg("rect", { x: px - r, y: py - r, width: 2 * r, height: 2 * r }, g);
    else svg("circle", { cx: px, cy: py, r }, g);
    // Heading: north up, so a heading psi points (sin psi, -cos psi) on the screen.
    const len = 2.4 * r + 6;
    svg("line", { x1: px, y1: py, x2: px + len * Math.sin(psi), y2: py - len * Math.cos(psi) }, g);
  }

  function arrow(parent, cx, cy, towardDeg, speed, cls, label) {
    const g = svg("g", { class: `env ${cls}` }, parent);
    svg("circle", { cx, cy, r: 22 }, g);
    if (speed > 0) {
      const a = (towardDeg * Math.PI) / 180;
      const dx = Math.sin(a);
      const dy = -Math.cos(a);
      const [x1, y1, x2, y2] = [cx - 16 * dx, cy - 16 * dy, cx + 16 * dx, cy + 16 * dy];
      svg("line", { x1, y1, x2: x2 - 5 * dx, y2: y2 - 5 * dy }, g);
      const [px, py] = [-dy, dx];
      const d = `M ${x2} ${y2} L ${x2 - 9 * dx + 5 * px} ${y2 - 9 * dy + 5 * py} L ${x2 - 9 * dx - 5 * px} ${y2 - 9 * dy - 5 * py} Z`;
      svg("path", { d }, g);
    }
    const text = svg("text", { x: cx + 30 > PLAN_SIZE - 150 ? cx - 150 : cx + 30, y: cy + 38 }, g);
    text.textContent = label;
  }

  function renderAllocation(s) {
    const a = s.allocation;
    setText($("alpha"), a ? fmt(a.alpha, 3) : "—");
    setText($("method"), a ? a.method : "—");
    const sat = $("saturated");
    setAttr(sat, "data-on", a && a.saturated ? "true" : "false");
    setText(sat, a ? (a.saturated ? "saturated" : "within limits") : "—");
    const table = $("tau");
    const labels = [["X", "N"], ["Y", "N"], ["N", "N·m"]];
    while (table.rows.length < 4) {
      const i = table.rows.length - 1;
      const row = table.insertRow();
      html("td", "", row, labels[i][0]);
      html("td", "uc", row);
      html("td", "d", row);
      const bars = html("td", "tau-bars", row);
      bar(bars, "small");
      bar(bars, "small output");
    }
    const peak = a ? Math.max(1, ...a.tau_uc.map((v) => Math.abs(v || 0)), ...a.tau_d.map((v) => Math.abs(v || 0))) : 1;
    for (let i = 0; i < 3; i++) {
      const row = table.rows[i + 1];
      const big = a ? Math.max(Math.abs(a.tau_uc[i] || 0), Math.abs(a.tau_d[i] || 0)) : 0;
      setText(row.cells[1], a ? force(a.tau_uc[i], labels[i][1], big) : "—");
      setText(row.cells[2], a ? force(a.tau_d[i], labels[i][1], big) : "—");
      const bars = row.cells[3].querySelectorAll(".bar");
      setBar(bars[0], a ? a.tau_uc[i] : null, -peak, peak);
      setBar(bars[1], a ? a.tau_d[i] : null, -peak, peak);
    }
  }

  function renderEnvironment(s) {
    const env = s.environment || {};
    const parts = [];
    parts.push(env.current ? `current ${fmt(env.current.speed_mps, 2)} m/s toward ${fmt(compass(env.current.toward_deg), 0)}°` : "current unknown");
    parts.push(env.wind ? `wind ${fmt(env.wind.speed_mps, 1)} m/s from ${fmt(compass(env.wind.from_deg), 0)}°` : "no wind given");
    setText($("environment"), parts.join(" · "));
  }

  function renderDetector(s) {
    const box = $("detector");
    const d = s.detector;
    const key = d ? JSON.stringify(d) : "";
    if (box.dataset.key === key) return;
    box.dataset.key = key;
    while (box.firstChild) box.removeChild(box.firstChild);
    if (!d) {
      box.textContent = "no detector in this graph";
      return;
    }
    html("div", "", box, `confirmed detections: ${d.detections}`);
    const table = html("table", "", box);
    for (const [name, state] of Object.entries(d.states || {})) {
      const row = table.insertRow();
      html("td", "", row, name);
      html("td", `state-${state}`, row, state);
    }
  }

  // A bar about zero, from the lower to the upper limit.
  function bar(parent, extra) {
    const b = html("div", `bar ${extra || ""}`, parent);
    html("div", `fill ${extra && extra.includes("output") ? "output" : ""}`, b);
    html("div", "zero", b);
    return b;
  }

  function setBar(b, value, lower, upper) {
    const fill = b.querySelector(".fill");
    const zero = b.querySelector(".zero");
    const lo = Number.isFinite(lower) ? Math.min(lower, 0) : -1;
    const hi = Number.isFinite(upper) ? Math.max(upper, 0) : 1;
    const range = hi - lo || 1;
    const z = (-lo / range) * 100;
    zero.style.left = `${z}%`;
    if (value === null || value === undefined || !Number.isFinite(value)) {
      fill.style.width = "0";
      return;
    }
    const v = Math.max(lo, Math.min(hi, value));
    const p = ((v - lo) / range) * 100;
    fill.style.left = `${Math.min(z, p)}%`;
    fill.style.width = `${Math.abs(p - z)}%`;
    fill.classList.toggle("at-limit", value >= hi * 0.999 || value <= lo * 0.999);
  }

  function renderThrusters(s) {
    const box = $("thrusters");
    const list = s.thrusters || [];
    const names = list.map((t) => t.name).join("\n");
    if (names !== thrusterNames) {
      thrusterNames = names;
      while (box.firstChild) box.removeChild(box.firstChild);
      for (const t of list) buildThruster(box, t.name);
    }
    for (const t of list) {
      const panel = box.querySelector(`[data-thruster="${CSS.escape(t.name)}"]`);
      if (!panel) continue;
      setAttr(panel, "data-healthy", String(t.healthy));
      setAttr(panel, "data-in-service", String(t.in_service));
      const health = panel.querySelector(".health");
      setAttr(health, "data-on", String(t.healthy));
      setText(health, t.healthy ? "healthy" : "failed");
      const service = panel.querySelector(".service");
      setAttr(service, "data-on", String(t.in_service));
      setText(service, t.in_service ? "in service" : "out of service");
      const rows = panel.querySelectorAll(".bar-row");
      setBar(rows[0].querySelector(".bar"), t.demand_n, t.lower_n, t.upper_n);
      const big = Math.max(Math.abs(t.lower_n || 0), Math.abs(t.upper_n || 0));
      setText(rows[0].querySelector(".val"), force(t.demand_n, "N", big));
      setBar(rows[1].querySelector(".bar"), t.output_n, t.lower_n, t.upper_n);
      setText(rows[1].querySelector(".val"), force(t.output_n, "N", big));
      const meta = [];
      if (t.azimuth) meta.push(`angle ${fmt(t.angle_deg, 1)}°`);
      meta.push(`util ${Number.isFinite(t.utilisation) ? Math.round(100 * t.utilisation) : "—"}%`);
      meta.push(`eff ${fmt(t.effectiveness, 2)}`);
      meta.push(`limits ${force(t.lower_n, "N", big)} … ${force(t.upper_n, "N", big)}`);
      setText(panel.querySelector(".th-meta"), meta.join("  "));
      const button = panel.querySelector(".service-btn");
      setText(button, t.in_service ? "take out of service" : "return to service");
      button.dataset.inService = String(t.in_service);
      button.disabled = s.mode !== "live";
    }
  }

  function buildThruster(box, name) {
    const panel = html("div", "thruster", box);
    panel.dataset.thruster = name;
    const head = html("div", "th-head", panel);
    html("span", "th-name", head, name).title = name;
    html("span", "badge health", head);
    html("span", "badge service", head);
    for (const label of ["demand", "output"]) {
      const row = html("div", "bar-row", panel);
      html("span", "lbl", row, label);
      bar(row, label === "output" ? "output" : "");
      html("span", "val", row, "—");
    }
    html("div", "th-meta", panel);
    const button = html("button", "service-btn", panel, "take out of service");
    button.type = "button";
    button.addEventListener("click", () => {
      const returning = button.dataset.inService === "false";
      const text = returning ? `Return thruster ${name} to service?` : `Take thruster ${name} out of service?`;
      ask(text, () => command("/api/thruster", { name, in_service: returning }, `thruster ${name} ${returning ? "to service" : "out of service"}`));
    });
  }

  function renderAlarms(s) {
    const list = $("alarms");
    const alarms = s.alarms || [];
    const keep = new Set(alarms.map((a) => String(a.id)));
    for (const item of Array.from(list.querySelectorAll(".alarm"))) if (!keep.has(item.dataset.id)) item.remove();
    let previous = null;
    for (const a of alarms) {
      let item = list.querySelector(`.alarm[data-id="${CSS.escape(String(a.id))}"]`);
      if (!item) item = buildAlarm(a);
      // Newest first, as the state lists them.
      const want = previous ? previous.nextSibling : list.firstChild;
      if (item !== want) list.insertBefore(item, want);
      previous = item;
      setAttr(item, "data-level", a.level);
      setAttr(item, "data-active", String(a.active));
      setAttr(item, "data-acknowledged", String(a.acknowledged));
      setText(item.querySelector(".time"), when(a.time));
      setText(item.querySelector(".level"), a.level);
      setText(item.querySelector(".name"), a.name);
      setText(item.querySelector(".message"), a.active ? a.message : `${a.message} (cleared)`);
      const ack = item.querySelector("button.ack");
      ack.disabled = a.acknowledged;
      setText(ack, a.acknowledged ? "acknowledged" : "Acknowledge");
    }
    let empty = list.querySelector(".empty");
    if (!alarms.length && !empty) empty = html("li", "empty", list, "no alarms");
    if (alarms.length && empty) empty.remove();
    const unacked = alarms.filter((a) => !a.acknowledged).length;
    setText($("alarm-count"), alarms.length ? `${alarms.length} shown, ${unacked} unacknowledged` : "");
  }

  function buildAlarm(a) {
    const item = document.createElement("li");
    item.className = "alarm";
    item.dataset.id = String(a.id);
    html("span", "time", item);
    html("span", "level", item);
    const text = html("span", "text", item);
    html("span", "name", text);
    html("span", "message", text);
    const ack = html("button", "ack", item, "Acknowledge");
    ack.type = "button";
    ack.addEventListener("click", () => command("/api/alarms/ack", { id: a.id }, `acknowledge alarm ${a.id}`));
    return item;
  }

  function renderGoal(s) {
    const el = $("goal");
    const g = s.goal;
    setAttr(el, "data-status", g ? g.status : "");
    if (!g) {
      setText(el, "no move in progress");
      return;
    }
    const target = g.target ? `to n ${fmt(g.target.n, 2)} e ${fmt(g.target.e, 2)} hdg ${fmt(g.target.heading_deg, 1)}° · ` : "";
    let text = `${g.status}: ${target}distance ${fmt(g.distance_m, 2)} m · heading error ${fmt(g.heading_error_deg, 1)}° · elapsed ${fmt(g.elapsed_s, 1)} s`;
    if (g.reason) text += ` · ${g.reason}`;
    setText(el, text);
  }

  function renderPlayback(s) {
    const bar = $("playback");
    const pb = s.playback;
    bar.hidden = !pb;
    if (!pb) return;
    const slider = $("slider");
    setAttr(slider, "min", String(pb.t0));
    setAttr(slider, "max", String(pb.t1));
    if (!sliderDragging) slider.value = String(pb.t);
    // Time into the bag (a real-time run's stamps are wall-clock seconds since 1970).
    setText($("playback-t"), `${fmt(pb.t - pb.t0, 2)} / ${fmt(pb.t1 - pb.t0, 2)} s${pb.playing ? " ▶" : ""}`);
    $("play").disabled = pb.playing;
    $("pause").disabled = !pb.playing;
  }

  // ------------------------------------------------------------ session and commands

  function showOutcome(ok, text) {
    const el = $("outcome");
    el.setAttribute("data-ok", ok === null ? "pending" : String(ok));
    el.textContent = text;
  }

  function askForToken(reason) {
    const el = $("session");
    setText(el, reason || "log in with the token");
    el.dataset.loggedIn = "false";
    el.dataset.attention = "true";
    $("token").dataset.attention = "true";
    $("token").focus();
  }

  async function login(token) {
    let res;
    let data;
    try {
      res = await fetch("/api/session", { method: "POST", headers: { Authorization: `Bearer ${token}` } });
      data = await res.json();
    } catch (err) {
      askForToken(`login failed: no answer (${err.message})`);
      return false;
    }
    if (!res.ok || !data.ok) {
      session = null;
      askForToken(`login refused: ${data.reason}`);
      return false;
    }
    session = data.session;
    sessionExpiresMs = Date.now() + 1000 * data.expires_in;
    const el = $("session");
    el.dataset.loggedIn = "true";
    el.dataset.attention = "false";
    $("token").dataset.attention = "false";
    $("token").value = "";
    const until = new Date(sessionExpiresMs).toLocaleTimeString();
    setText(el, `logged in until ${until}`);
    return true;
  }

  async function command(path, body, label) {
    if (!session) {
      showOutcome(false, `${label}: not sent — log in with the token first`);
      askForToken("log in to command");
      return;
    }
    showOutcome(null, `${label}: sending…`);
    let res;
    let data;
    try {
      res = await fetch(path, {
        method: "POST",
        headers: { "Content-Type": "application/json", Authorization: `Bearer ${session}` },
        body: JSON.stringify(body),
      });
      data = await res.json();
    } catch (err) {
      showOutcome(false, `${label}: no answer from the console (${err.message})`);
      return;
    }
    if (res.status === 401) {
      session = null;
      askForToken(data.reason || "session expired: log in again");
    }
    if (res.ok && data.ok) showOutcome(true, `${label}: acknowledged — ${data.reason}`);
    else showOutcome(false, `${label}: refused — ${data.reason}${res.status === 200 ? "" : ` (HTTP ${res.status})`}`);
  }

  function ask(text, run) {
    pending = { text, run };
    setText($("confirm-text"), text);
    $("confirm-bar").hidden = false;
  }

  function settle(confirmed) {
    const action = pending;
    pending = null;
    $("confirm-bar").hidden = true;
    setText($("confirm-text"), "");
    if (!confirmed) {
      if (proposal) {
        proposal = null;
        schedule();
      }
      if (action) showOutcome(false, `cancelled: ${action.text}`);
      return;
    }
    if (action) action.run();
  }

  // The set-point form, checked before anything is sent: a message, and nothing sent, when it is not a place.
  function readSetpoint() {
    const fields = [
      ["sp-n", "n", MAX_COORDINATE_M, "m"],
      ["sp-e", "e", MAX_COORDINATE_M, "m"],
      ["sp-heading", "heading", MAX_HEADING_DEG, "deg"],
    ];
    const out = {};
    let error = null;
    for (const [id, name, limit, unit] of fields) {
      const input = $(id);
      const raw = input.value.trim();
      let problem = null;
      const value = Number(raw);
      if (raw === "") problem = `${name}: empty`;
      else if (!Number.isFinite(value)) problem = `${name}: ${JSON.stringify(raw)} is not a number`;
      else if (Math.abs(value) > limit) problem = `${name}: ${value} ${unit} is out of range [-${limit}, ${limit}] ${unit}`;
      input.setAttribute("aria-invalid", problem ? "true" : "false");
      if (problem && !error) error = problem;
      out[name] = value;
    }
    return error ? { error } : { n: out.n, e: out.e, heading_deg: out.heading };
  }

  function sendSetpoint(sp) {
    const label = `move to n ${sp.n.toFixed(2)} e ${sp.e.toFixed(2)} heading ${sp.heading_deg.toFixed(1)}°`;
    return command("/api/setpoint", { n: sp.n, e: sp.e, heading_deg: sp.heading_deg }, label);
  }

  function onSetpointSubmit(event) {
    event.preventDefault();
    const sp = readSetpoint();
    if (sp.error) {
      setText($("sp-message"), `not sent: ${sp.error}`);
      showOutcome(false, `set-point not sent: ${sp.error}`);
      return;
    }
    setText($("sp-message"), "");
    proposal = null;
    sendSetpoint(sp);
  }

  // A click on the plan proposes a set-point there, dashed, that the operator must confirm.
  function onPlanClick(event) {
    if (!transform) return;
    const plan = $("plan");
    const pt = plan.createSVGPoint();
    pt.x = event.clientX;
    pt.y = event.clientY;
    const local = pt.matrixTransform(plan.getScreenCTM().inverse());
    const e = transform.ce + (local.x - PLAN_SIZE / 2) / transform.k;
    const n = transform.cn - (local.y - PLAN_SIZE / 2) / transform.k;
    const s = dp.lastState || {};
    const typed = Number($("sp-heading").value.trim());
    let heading = 0;
    if ($("sp-heading").value.trim() !== "" && Number.isFinite(typed) && Math.abs(typed) <= MAX_HEADING_DEG) heading = typed;
    else if (s.setpoint) heading = s.setpoint.heading_deg;
    else if (s.pose) heading = s.pose.heading_deg;
    proposal = { n: Math.round(n * 100) / 100, e: Math.round(e * 100) / 100, heading_deg: Math.round(heading * 10) / 10 };
    $("sp-n").value = proposal.n.toFixed(2);
    $("sp-e").value = proposal.e.toFixed(2);
    $("sp-heading").value = proposal.heading_deg.toFixed(1);
    const away = s.pose ? ` (${Math.hypot(proposal.n - s.pose.n, proposal.e - s.pose.e).toFixed(1)} m from here)` : "";
    const sp = proposal;
    ask(`Move to n ${sp.n.toFixed(2)} m, e ${sp.e.toFixed(2)} m, heading ${sp.heading_deg.toFixed(1)}°${away}?`, () => {
      proposal = null;
      schedule();
      sendSetpoint(sp);
    });
    schedule();
  }

  // ------------------------------------------------------------ playback

  async function playback(body) {
    try {
      const res = await fetch("/api/playback", {
        method: "POST",
        headers: { "Content-Type": "application/json" },
        body: JSON.stringify(body),
      });
      const data = await res.json();
      if (!data.ok) showOutcome(false, `playback: refused — ${data.reason}`);
    } catch (err) {
      showOutcome(false, `playback: no answer (${err.message})`);
    }
  }

  // ------------------------------------------------------------ start

  function start() {
    $("sp-form").addEventListener("submit", onSetpointSubmit);
    $("hold").addEventListener("click", () => {
      proposal = null;
      command("/api/hold", {}, "hold position here");
    });
    $("confirm").addEventListener("click", () => settle(true));
    $("cancel").addEventListener("click", () => settle(false));
    $("plan").addEventListener("click", onPlanClick);
    $("login-form").addEventListener("submit", (event) => {
      event.preventDefault();
      const token = $("token").value.trim();
      if (!token) {
        askForToken("enter the token first");
        return;
      }
      login(token);
    });
    $("play").addEventListener("click", () => playback({ op: "play" }));
    $("pause").addEventListener("click", () => playback({ op: "pause" }));
    const slider = $("slider");
    slider.addEventListener("pointerdown", () => {
      sliderDragging = true;
    });
    slider.addEventListener("input", () => {
      const now = Date.now();
      if (now - lastSeekMs >= SEEK_INTERVAL_MS && send({ op: "seek", t: Number(slider.value) })) lastSeekMs = now;
    });
    slider.addEventListener("change", () => {
      sliderDragging = false;
      playback({ op: "seek", t: Number(slider.value) });
    });

    // A token in the URL fragment (dp-console prints that URL): exchanged for a session, then taken out
    // of the address bar and the history, so that it is not left lying about.
    const match = /(?:^#|&)token=([^&]+)/.exec(location.hash);
    if (match) {
      history.replaceState(null, "", location.pathname + location.search);
      login(decodeURIComponent(match[1]));
    }
    connect();
  }

  if (document.readyState === "loading") document.addEventListener("DOMContentLoaded", start);
  else start();
})();
