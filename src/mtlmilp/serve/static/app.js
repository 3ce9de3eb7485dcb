// mtlmilp live page: plain JS + SVG, no build step. Protocol: docs/protocol.md.
"use strict";
(function () {
  const NS = "http://www.w3.org/2000/svg";
  const svg = document.getElementById("workspace");
  const $ = (id) => document.getElementById(id);
  const token = new URLSearchParams(location.search).get("token");
  let gesture = null; // the mouse gesture in progress: {kind: draw | drag, ...}
  const state = { world: null, last: null, frames: 0, executed: [], plan: [], ws: null, errors: [], drawn: 0 };
  window.mtl = state; // for tests and the curious: the latest world, frame and counts

  // --- geometry: world (x, y) <-> SVG (x, -y) <-> screen ------------------------------------------
  function toSvg(p) { return [p[0], -p[1]]; }
  function eventWorld(ev) {
    const pt = svg.createSVGPoint();
    pt.x = ev.clientX; pt.y = ev.clientY;
    const q = pt.matrixTransform(svg.getScreenCTM().inverse());
    return [q.x, -q.y];
  }
  state.toScreen = function (x, y) { // page coordinates of a world point (used by the browser test)
    const pt = svg.createSVGPoint();
    pt.x = x; pt.y = -y;
    const q = pt.matrixTransform(svg.getScreenCTM());
    return { x: q.x, y: q.y };
  };
  function el(name, attrs, parent) {
    const e = document.createElementNS(NS, name);
    for (const k in attrs) e.setAttribute(k, attrs[k]);
    (parent || svg).appendChild(e);
    return e;
  }
  function points(list) { return list.map((p) => toSvg(p).join(",")).join(" "); }

  // --- drawing ---------------------------------------------------------------------------------
  let layers = null;
  const shapes = new Map(); // region name -> {poly, label}: kept across redraws, so a double-click finds the same element
  function niceStep(range, target) { // 1, 2 or 5 times a power of ten, nearest to `range / target`
    const raw = range / target, mag = Math.pow(10, Math.floor(Math.log10(raw)));
    let best = mag;
    for (const m of [1, 2, 5, 10]) if (Math.abs(Math.log(m * mag / raw)) < Math.abs(Math.log(best / raw))) best = m * mag;
    return best;
  }
  function ticks(lo, hi, step) {
    const digits = Math.max(0, -Math.floor(Math.log10(step) + 1e-9));
    const out = [];
    for (let k = Math.ceil(lo / step - 1e-9); k * step <= hi + 1e-9 * step; k += 1) {
      const value = k * step; // k * step, not a running sum: no drift
      out.push({ value: Math.abs(value) < 1e-12 * step ? 0 : value, text: value.toFixed(digits) });
    }
    return out;
  }
  function drawAxes(world, x0, x1, y0, y1, parent) {
    // ticks and grid lines at round values of the outputs, their names along the axes
    const names = world.output_names || ["y0", "y1"], fs = 0.026 * state.span, tick = 0.012 * state.span;
    const step = niceStep(state.span, 6); // one step for both axes: the plot has equal scales
    for (const t of ticks(x0, x1, step)) {
      el("line", { x1: t.value, x2: t.value, y1: -y1, y2: -y0, class: "grid" }, parent);
      el("line", { x1: t.value, x2: t.value, y1: -y0, y2: -y0 + tick, class: "tick" }, parent);
      el("text", { x: t.value, y: -y0 + tick + fs, class: "tick x", "text-anchor": "middle", "font-size": fs,
                   "data-value": t.value }, parent).textContent = t.text;
    }
    for (const t of ticks(y0, y1, step)) {
      el("line", { x1: x0, x2: x1, y1: -t.value, y2: -t.value, class: "grid" }, parent);
      el("line", { x1: x0 - tick, x2: x0, y1: -t.value, y2: -t.value, class: "tick" }, parent);
      el("text", { x: x0 - 1.5 * tick, y: -t.value + 0.35 * fs, class: "tick y", "text-anchor": "end", "font-size": fs,
                   "data-value": t.value }, parent).textContent = t.text;
    }
    el("text", { x: (x0 + x1) / 2, y: -y0 + tick + 2.3 * fs, class: "axis-name x", "text-anchor": "middle",
                 "font-size": fs }, parent).textContent = names[0];
    const yx = x0 - 1.5 * tick - 3.2 * fs, yy = -(y0 + y1) / 2;
    el("text", { x: yx, y: yy, class: "axis-name y", "text-anchor": "middle", "font-size": fs,
                 transform: `rotate(-90 ${yx} ${yy})` }, parent).textContent = names[1];
  }
  function setup(world) {
    svg.textContent = "";
    shapes.clear();
    const ws = world.workspace || [[-1, 1], [-1, 1]];
    const [x0, x1] = ws[0], [y0, y1] = ws[1];
    const w = x1 - x0, h = y1 - y0, span = Math.max(w, h);
    const pad = 0.03 * span, left = 0.13 * span, bottom = 0.10 * span; // room for the tick labels and names
    svg.setAttribute("viewBox", `${x0 - left} ${-y1 - pad} ${w + left + pad} ${h + pad + bottom}`);
    state.span = span;
    const axes = el("g", { class: "axes" });
    drawAxes(world, x0, x1, y0, y1, axes);
    el("rect", { x: x0, y: -y1, width: w, height: h, class: "frame" });
    layers = { regions: el("g", {}), labels: el("g", {}), executed: el("polyline", { class: "executed", points: "" }),
               plan: el("polyline", { class: "plan", points: "" }),
               robot: el("circle", { class: "robot", r: 0.018 * state.span, cx: 0, cy: 0 }),
               drawing: el("rect", { class: "drawing", visibility: "hidden" }) };
  }
  function drawRegions() {
    // update the polygons in place: one rebuilt between the two clicks of a double-click gets no dblclick
    const regions = state.world.regions;
    for (const name of Object.keys(regions)) {
      const r = regions[name];
      if (!r.vertices) continue;
      let shape = shapes.get(name);
      if (!shape) {
        const poly = el("polygon", { "data-name": name }, layers.regions);
        poly.addEventListener("mousedown", (ev) => startDrag(ev, name));
        poly.addEventListener("dblclick", (ev) => {
          ev.preventDefault();
          const now = state.world.regions[name];
          if (now && now.user) send({ type: "remove", name });
        });
        const label = el("text", { class: "label", "text-anchor": "middle" }, layers.labels);
        label.textContent = name;
        shape = { poly, label };
        shapes.set(name, shape);
      }
      shape.poly.setAttribute("class", `region ${r.kind}${r.user ? " user" : ""}`);
      if (!(gesture && gesture.kind === "drag" && gesture.name === name)) { // not under the user's mouse
        shape.poly.setAttribute("points", points(r.vertices));
      }
      const c = r.vertices.reduce((a, p) => [a[0] + p[0] / r.vertices.length, a[1] + p[1] / r.vertices.length], [0, 0]);
      Object.entries({ x: toSvg(c)[0], y: toSvg(c)[1], "font-size": 0.028 * state.span })
        .forEach(([k, v]) => shape.label.setAttribute(k, v));
    }
    for (const [name, shape] of shapes) {
      if (!regions[name] || !regions[name].vertices) { shape.poly.remove(); shape.label.remove(); shapes.delete(name); }
    }
  }
  function drawPaths() {
    layers.executed.setAttribute("points", points(state.executed));
    layers.plan.setAttribute("points", points(state.plan));
    const finished = state.world && state.world.phase === "finished";
    const here = state.last && !finished ? state.last.y : (state.executed[state.executed.length - 1] || null);
    if (here) { const s = toSvg(here); layers.robot.setAttribute("cx", s[0]); layers.robot.setAttribute("cy", s[1]); }
    layers.robot.setAttribute("class", "robot" + (state.last && state.last.braking ? " braking" : ""));
  }

  // --- panel -----------------------------------------------------------------------------------
  function banner(text, kind) {
    const b = $("banner");
    b.textContent = text || "";
    b.className = "banner " + (text ? kind : "hidden");
  }
  function showWorld(w) {
    $("scenario").textContent = w.scenario;
    $("formula").textContent = w.formula;
    $("mode").textContent = `${w.mode}, ${w.method}, plant ${w.plant}, dt ${w.dt} s, budget ${(w.budget_s * 1e3).toFixed(0)} ms`;
    $("pause").textContent = w.phase === "paused" ? "Resume" : "Pause";
    if (w.output_names.length !== 2) {
      banner(`This page draws 2-D workspaces; ${w.scenario} has ${w.output_names.length} outputs (the WebSocket works).`, "bad");
    } else if (w.phase === "finished" && w.verdict) {
      // the server's sentence for the verdict (satisfied, below the margin by how much and where, violated)
      const v = w.verdict, kinds = {satisfied: "good", satisfied_below_margin: "warn"};
      banner(`Run over: ${v.label || v.status}. Press Reset to run again.`, kinds[v.status] || "bad");
    } else if (!(state.last && state.last.status === "infeasible")) {
      banner("", "");
    }
  }
  function showInput(m) {
    $("t").textContent = `${m.t.toFixed(2)} s`;
    const label = m.status + (m.braking ? " (braking)" : "");
    $("status").innerHTML = `<span class="${m.status}">${label}</span> #${m.step}`;
    $("solve").textContent = `${(m.solve_s * 1e3).toFixed(1)} ms${m.over_budget ? " (over budget)" : ""}`;
    $("rho").textContent = m.robustness === null ? "-" : m.robustness.toFixed(4);
    $("message").textContent = m.message || "";
    if (m.status === "infeasible") {
      banner("The specification can no longer be met: the robot brakes. Remove or move the obstacle, or Reset.", "bad");
    } else if (!state.world || state.world.phase !== "finished") {
      banner("", "");
    }
    const row = document.createElement("tr");
    const rho = m.robustness === null ? "-" : m.robustness.toFixed(3);
    row.innerHTML = `<td>${m.step}</td><td class="${m.status}">${m.status}</td><td>${(m.solve_s * 1e3).toFixed(1)}</td><td>${rho}</td>`;
    const body = document.querySelector("#log tbody");
    body.insertBefore(row, body.firstChild);
    while (body.children.length > 14) body.removeChild(body.lastChild);
  }

  // --- the socket ------------------------------------------------------------------------------
  function send(msg) {
    if (state.ws && state.ws.readyState === WebSocket.OPEN) state.ws.send(JSON.stringify(msg));
  }
  state.send = send;
  function connect() {
    const url = `${location.protocol === "https:" ? "wss" : "ws"}://${location.host}/ws` +
                (token ? `?token=${encodeURIComponent(token)}` : "");
    const ws = new WebSocket(url);
    state.ws = ws;
    ws.onmessage = (ev) => {
      const m = JSON.parse(ev.data);
      if (m.type === "world") {
        const first = !state.world;
        const restarted = state.world && m.next_step < (state.last ? state.last.step + 1 : 0);
        state.world = m;
        if (first) setup(m);
        if (first || restarted || m.next_step === 0 || m.phase === "finished") {
          state.executed = m.executed.slice();
          if (m.next_step === 0) { state.last = null; state.plan = []; document.querySelector("#log tbody").textContent = ""; }
        }
        drawRegions(); showWorld(m); drawPaths();
      } else if (m.type === "input") {
        state.frames += 1;
        if (m.step === 0) { state.executed = []; document.querySelector("#log tbody").textContent = ""; }
        state.last = m;
        state.executed.push(m.y);
        state.plan = m.plan_y;
        showInput(m); drawPaths();
      } else if (m.type === "error") {
        state.errors.push(m.message);
        $("errors").textContent = m.message;
      }
    };
    ws.onclose = () => { $("mode").textContent = "disconnected; retrying"; setTimeout(connect, 2000); };
  }

  // --- mouse: draw an obstacle, drag a region ---------------------------------------------------
  svg.addEventListener("mousedown", (ev) => {
    if (gesture || !state.world) return;
    const p = eventWorld(ev);
    gesture = { kind: "draw", p0: p, p1: p };
    ev.preventDefault();
  });
  function startDrag(ev, name) {
    ev.stopPropagation(); ev.preventDefault();
    gesture = { kind: "drag", name, p0: eventWorld(ev), p1: eventWorld(ev) };
  }
  window.addEventListener("mousemove", (ev) => {
    if (!gesture) return;
    gesture.p1 = eventWorld(ev);
    const [a, b] = [gesture.p0, gesture.p1];
    if (gesture.kind === "draw") {
      const s0 = toSvg([Math.min(a[0], b[0]), Math.max(a[1], b[1])]);
      Object.entries({ x: s0[0], y: s0[1], width: Math.abs(b[0] - a[0]), height: Math.abs(b[1] - a[1]), visibility: "visible" })
        .forEach(([k, v]) => layers.drawing.setAttribute(k, v));
    } else {
      const poly = layers.regions.querySelector(`[data-name="${gesture.name}"]`);
      const r = state.world.regions[gesture.name];
      if (poly && r) poly.setAttribute("points", points(r.vertices.map((p) => [p[0] + b[0] - a[0], p[1] + b[1] - a[1]])));
    }
  });
  window.addEventListener("mouseup", () => {
    if (!gesture) return;
    const g = gesture; gesture = null;
    layers.drawing.setAttribute("visibility", "hidden");
    const dx = g.p1[0] - g.p0[0], dy = g.p1[1] - g.p0[1], tiny = 0.01 * state.span;
    if (g.kind === "draw") {
      if (Math.abs(dx) < tiny || Math.abs(dy) < tiny) return;
      let name;
      do { state.drawn += 1; name = `obstacle${state.drawn}`; } while (state.world.regions[name]);
      send({ type: "region", name, box: [[Math.min(g.p0[0], g.p1[0]), Math.max(g.p0[0], g.p1[0])],
                                         [Math.min(g.p0[1], g.p1[1]), Math.max(g.p0[1], g.p1[1])]] });
    } else {
      const r = state.world.regions[g.name];
      if (!r || (Math.abs(dx) < 1e-9 && Math.abs(dy) < 1e-9)) { drawRegions(); return; }
      // {y : A y <= b} moved by d is {y : A y <= b + A d}
      send({ type: "region", name: g.name, A: r.A, b: r.b.map((bi, i) => bi + r.A[i][0] * dx + r.A[i][1] * dy) });
    }
  });
  $("pause").addEventListener("click", () => send({ type: "pause", paused: !(state.world && state.world.phase === "paused") }));
  $("reset").addEventListener("click", () => send({ type: "reset" }));
  connect();
})();
