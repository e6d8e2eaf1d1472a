(function () {
  "use strict";
  const D = JSON.parse(document.getElementById("fleetform-data").textContent);
  const K = D.t.length, N = D.names.length;
  // scene coordinates (right, forward, up when the camera is at azimuth 0): NED as east, north, up;
  // the unicycles' plane as x, y, 0 (the thesis's axes: x to the right, y up when seen from above)
  const PLANE = D.scene === "plane";
  const enu = PLANE
    ? (p) => (p && p[0] !== null && p[1] !== null ? [p[0], p[1], 0] : null)
    : (p) => (p && p[0] !== null && p[1] !== null && p[2] !== null ? [p[1], p[0], -p[2]] : null);
  const P = D.rho.map((fr) => fr.map(enu));
  const PR = D.rho_r.map((fr) => fr.map(enu));
  const F = D.formation ? D.formation.rho_f.map(enu) : null;
  const $ = (id) => document.getElementById(id);
  const view = $("view"), ctx = view.getContext("2d");
  const plots = $("plots"), pctx = plots.getContext("2d");
  const slider = $("slider"), playBtn = $("play"), timeEl = $("time"), speedSel = $("speed");
  const trailsBox = $("trails");
  let k = 0, playing = false, simT = K ? D.t[0] : 0, lastTs = null;

  // --- scene extent and sizes ---
  const lo = [Infinity, Infinity, Infinity], hi = [-Infinity, -Infinity, -Infinity];
  const grow = (p) => { if (!p || !isFinite(p[0] + p[1] + p[2])) return; for (let c = 0; c < 3; c++) { lo[c] = Math.min(lo[c], p[c]); hi[c] = Math.max(hi[c], p[c]); } };
  // the scene box: the references and the formation centre, then the vehicles that stay within
  // ten times that box of it (a diverging run's last samples would shrink the picture to a point;
  // they are still drawn, off the box, and the wheel zooms out)
  PR.forEach((fr) => fr.forEach(grow)); if (F) F.forEach(grow);
  for (let c = 0; c < 3; c++) if (!(hi[c] >= lo[c])) { lo[c] = 0; hi[c] = 0; }
  const rc = [0, 1, 2].map((c) => 0.5 * (lo[c] + hi[c]));
  const rr = Math.max(1, 0.5 * Math.hypot(hi[0] - lo[0], hi[1] - lo[1], hi[2] - lo[2]));
  P.forEach((fr) => fr.forEach((p) => { if (p && Math.hypot(p[0] - rc[0], p[1] - rc[1], p[2] - rc[2]) <= 10 * rr) grow(p); }));
  const center = [0, 1, 2].map((c) => 0.5 * (lo[c] + hi[c]));
  const radius = Math.max(0.5, 0.5 * Math.hypot(hi[0] - lo[0], hi[1] - lo[1], hi[2] - lo[2]));
  let L = 0.06 * radius;
  if (N > 1 && K) {
    let dmin = Infinity; const r0 = PR[0], m = Math.min(N, 200);
    for (let i = 0; i < m; i++) for (let j = i + 1; j < m; j++) if (r0[i] && r0[j]) dmin = Math.min(dmin, Math.hypot(r0[i][0] - r0[j][0], r0[i][1] - r0[j][1], r0[i][2] - r0[j][2]));
    if (dmin > 0 && isFinite(dmin)) L = Math.min(L, 0.3 * dmin);
  }
  L = Math.max(L, 0.01 * radius);
  const niceStep = (x) => { const e = Math.pow(10, Math.floor(Math.log10(x))), m = x / e; return (m < 1.5 ? 1 : m < 3.5 ? 2 : m < 7.5 ? 5 : 10) * e; };
  // a square ground grid under the whole scene, at its lowest altitude
  const gridHalf = 0.5 * Math.max(hi[0] - lo[0], hi[1] - lo[1], radius);
  const gridStep = niceStep(gridHalf / 3);
  const ge0 = Math.floor((center[0] - gridHalf) / gridStep) * gridStep, ge1 = Math.ceil((center[0] + gridHalf) / gridStep) * gridStep;
  const gn0 = Math.floor((center[1] - gridHalf) / gridStep) * gridStep, gn1 = Math.ceil((center[1] + gridHalf) / gridStep) * gridStep;

  // --- camera ---
  const HOME = PLANE ? { az: 0, el: 1.1, zoom: 1 } : { az: 0.6, el: 0.45, zoom: 1 };
  const cam = Object.assign({}, HOME);
  let W = 1, H = 1, Rt, Up, Fw;
  function basis() {
    const ca = Math.cos(cam.az), sa = Math.sin(cam.az), ce = Math.cos(cam.el), se = Math.sin(cam.el);
    Rt = [ca, -sa, 0]; Fw = [ce * sa, ce * ca, -se]; Up = [se * sa, se * ca, ce];
  }
  const dot = (a, b) => a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
  function project(p) {
    const d = [p[0] - center[0], p[1] - center[1], p[2] - center[2]];
    const dist = 4 * radius, z = dot(d, Fw), s = dist / (dist + z);
    const scale = (0.45 * Math.min(W, H) / radius) * cam.zoom * s;
    return [W / 2 + dot(d, Rt) * scale, H / 2 - dot(d, Up) * scale, z, s];
  }
  function fit(c) {
    const r = c.getBoundingClientRect(), dpr = window.devicePixelRatio || 1;
    const w = Math.max(1, Math.round(r.width * dpr)), h = Math.max(1, Math.round(r.height * dpr));
    const changed = c.width !== w || c.height !== h;
    if (changed) { c.width = w; c.height = h; }
    return [Math.max(1, r.width), Math.max(1, r.height), dpr, changed];
  }
  const add = (a, b, s) => [a[0] + s * b[0], a[1] + s * b[1], a[2] + s * b[2]];
  function seg(g, a, b) { if (!a || !b) return; const p = project(a), q = project(b); g.beginPath(); g.moveTo(p[0], p[1]); g.lineTo(q[0], q[1]); g.stroke(); }
  function arrow(g, a, dir, len, color, width) {
    const b = add(a, dir, len), p = project(a), q = project(b);
    g.strokeStyle = color; g.fillStyle = color; g.lineWidth = width;
    g.beginPath(); g.moveTo(p[0], p[1]); g.lineTo(q[0], q[1]); g.stroke();
    const dx = q[0] - p[0], dy = q[1] - p[1], l = Math.hypot(dx, dy);
    if (l < 3) return;
    const ux = dx / l, uy = dy / l, h = Math.min(8, 0.35 * l);
    g.beginPath(); g.moveTo(q[0], q[1]); g.lineTo(q[0] - h * ux + 0.5 * h * uy, q[1] - h * uy - 0.5 * h * ux);
    g.lineTo(q[0] - h * ux - 0.5 * h * uy, q[1] - h * uy + 0.5 * h * ux); g.closePath(); g.fill();
  }
  const col = PLANE
    ? (R9, j) => (R9 && R9[j] !== null ? [R9[j], R9[3 + j], R9[6 + j]] : null)
    : (R9, j) => enu([R9[j], R9[3 + j], R9[6 + j]]);

  function drawView() {
    const [w, h, dpr] = fit(view); W = w; H = h; basis();
    const g = ctx; g.setTransform(dpr, 0, 0, dpr, 0, 0);
    const bg = g.createLinearGradient(0, 0, 0, H); bg.addColorStop(0, "#fbfcfe"); bg.addColorStop(1, "#e9eef5");
    g.fillStyle = bg; g.fillRect(0, 0, W, H);
    // ground grid at the lowest altitude
    g.strokeStyle = "#c9d1dd"; g.lineWidth = 1; g.setLineDash([]);
    const z0 = lo[2], eps = 1e-6 * gridStep;
    for (let x = ge0; x <= ge1 + eps; x += gridStep) seg(g, [x, gn0, z0], [x, gn1, z0]);
    for (let y = gn0; y <= gn1 + eps; y += gridStep) seg(g, [ge0, y, z0], [ge1, y, z0]);
    if (!K) return;
    // paths: formation centre and references (faint), trails up to now
    g.lineWidth = 1; g.setLineDash([4, 4]);
    if (F) { g.strokeStyle = "rgba(90,90,90,0.45)"; poly(g, F, K - 1, (fr) => fr); }
    for (let i = 0; i < N; i++) { g.strokeStyle = hexA(D.colors[i], 0.45); poly(g, PR, K - 1, (fr) => fr[i]); }
    g.setLineDash([]);
    if (trailsBox.checked) for (let i = 0; i < N; i++) { g.strokeStyle = hexA(D.colors[i], 0.75); g.lineWidth = 1.6; poly(g, P, k, (fr) => fr[i]); }
    // graph edges between coupled agents
    g.strokeStyle = "rgba(60,60,80,0.55)"; g.lineWidth = 1.2; g.setLineDash([6, 4]);
    for (const e of D.edges) seg(g, P[k][e[0]], P[k][e[1]]);
    g.setLineDash([]);
    // formation frame
    if (F && F[k]) {
      const Rf = D.formation.R_f[k], o = F[k], len = Math.max(3 * L, 0.18 * radius);
      const names = ["x_F", "y_F", "z_F"], cols = ["#b03a2e", "#1e8449", "#2c3e90"];
      for (let j = 0; j < (PLANE ? 2 : 3); j++) {
        const a = col(Rf, j); if (!a) continue;
        arrow(g, o, a, len, cols[j], 2);
        const q = project(add(o, a, len * 1.12)); g.fillStyle = cols[j]; g.font = "12px sans-serif"; g.fillText(names[j], q[0] + 2, q[1] - 2);
      }
      const q = project(o); g.fillStyle = "#333"; g.beginPath(); g.arc(q[0], q[1], 3, 0, 2 * Math.PI); g.fill();
    }
    // shadows on the ground: where each agent is above the grid (robots in the plane are on it)
    if (!PLANE) for (let i = 0; i < N; i++) {
      const c = P[k][i]; if (!c) continue;
      const gp = [c[0], c[1], z0], q = project(gp);
      g.strokeStyle = "rgba(80,90,110,0.25)"; g.lineWidth = 1; seg(g, c, gp);
      g.fillStyle = "rgba(60,70,90,0.25)"; g.beginPath(); g.ellipse(q[0], q[1], 5, 2.5, 0, 0, 2 * Math.PI); g.fill();
    }
    // agents, far first
    const order = [];
    for (let i = 0; i < N; i++) if (P[k][i]) order.push([project(P[k][i])[2], i]);
    order.sort((a, b) => b[0] - a[0]);
    for (const [, i] of order) (PLANE ? drawRobot : drawAgent)(g, i);
    axesTriad(g);
  }
  function poly(g, arr, upto, pick) {
    g.beginPath(); let pen = false;
    for (let j = 0; j <= upto; j++) { const p = pick(arr[j]); if (!p) { pen = false; continue; } const q = project(p); if (pen) g.lineTo(q[0], q[1]); else { g.moveTo(q[0], q[1]); pen = true; } }
    g.stroke();
  }
  function hexA(hex, a) { const v = parseInt(hex.slice(1), 16); return `rgba(${(v >> 16) & 255},${(v >> 8) & 255},${v & 255},${a})`; }
  function drawAgent(g, i) {
    const c = P[k][i], r = PR[k][i], R9 = D.R[k][i], color = D.colors[i];
    if (r) { // reference ring and error line
      g.strokeStyle = hexA(color, 0.9); g.lineWidth = 1; seg(g, c, r);
      const q = project(r); g.lineWidth = 1.5; g.beginPath(); g.arc(q[0], q[1], Math.max(3, 0.5 * L * q[3] * scalePx()), 0, 2 * Math.PI); g.stroke();
    }
    const e1 = col(R9, 0), e2 = col(R9, 1), e3 = col(R9, 2);
    if (!e1 || !e2 || !e3) return;
    const s2 = Math.SQRT1_2, a1 = add(e1, e2, 1).map((x) => x * s2), a2 = add(e1, e2, -1).map((x) => x * s2);
    const ends = [add(c, a1, L), add(c, a1, -L), add(c, a2, L), add(c, a2, -L)];
    g.strokeStyle = "#2b2f36"; g.lineWidth = 2.5; seg(g, ends[0], ends[1]); seg(g, ends[2], ends[3]);
    const rr = Math.max(2.5, 0.38 * L * scalePx() * project(c)[3]);
    for (const p of ends) { const q = project(p); g.fillStyle = hexA(color, 0.35); g.strokeStyle = color; g.lineWidth = 1.5; g.beginPath(); g.arc(q[0], q[1], rr, 0, 2 * Math.PI); g.fill(); g.stroke(); }
    arrow(g, c, e1, 1.5 * L, color, 2.5);            // heading: body x
    arrow(g, c, e3.map((x) => -x), 1.8 * L, "#222", 1.5); // thrust axis: -e3 of B
    const q = project(c); g.fillStyle = color; g.beginPath(); g.arc(q[0], q[1], 3, 0, 2 * Math.PI); g.fill();
    if (N <= 12) { g.fillStyle = "#222"; g.font = "12px sans-serif"; g.fillText(D.names[i], q[0] + 6, q[1] + 14); }
  }
  function drawRobot(g, i) {
    const c = P[k][i], r = PR[k][i], color = D.colors[i], ph = D.phi[k][i], phr = D.phi_r[k][i];
    if (r) { // reference ring, its heading, and the error line
      g.strokeStyle = hexA(color, 0.9); g.lineWidth = 1; seg(g, c, r);
      const q = project(r); g.lineWidth = 1.5; g.beginPath(); g.arc(q[0], q[1], Math.max(3, 0.5 * L * q[3] * scalePx()), 0, 2 * Math.PI); g.stroke();
      if (phr !== null) arrow(g, r, [Math.cos(phr), Math.sin(phr), 0], 1.2 * L, hexA(color, 0.8), 1.2);
    }
    if (!c || ph === null) return;
    const hd = [Math.cos(ph), Math.sin(ph), 0], lt = [-Math.sin(ph), Math.cos(ph), 0];
    const at = (a, b) => add(add(c, hd, a * L), lt, b * L);
    // body: a pentagon pointing along the heading (body x)
    const body = [at(-0.8, -0.6), at(0.5, -0.6), at(0.95, 0), at(0.5, 0.6), at(-0.8, 0.6)].map(project);
    g.fillStyle = hexA(color, 0.35); g.strokeStyle = color; g.lineWidth = 1.5; g.beginPath();
    body.forEach((q, m) => (m ? g.lineTo(q[0], q[1]) : g.moveTo(q[0], q[1]))); g.closePath(); g.fill(); g.stroke();
    // wheels: left at +y of B, right at -y of B; red while a wheel force is clipped at its limit
    g.strokeStyle = D.sat[k][i] ? "#d62728" : "#2b2f36"; g.lineWidth = 4;
    seg(g, at(-0.4, 0.75), at(0.4, 0.75)); seg(g, at(-0.4, -0.75), at(0.4, -0.75));
    arrow(g, c, hd, 1.6 * L, color, 2.5); // heading
    const q = project(c); g.fillStyle = color; g.beginPath(); g.arc(q[0], q[1], 3, 0, 2 * Math.PI); g.fill();
    if (N <= 12) { g.fillStyle = "#222"; g.font = "12px sans-serif"; g.fillText(D.names[i], q[0] + 6, q[1] + 14); }
  }
  function scalePx() { return (0.45 * Math.min(W, H) / radius) * cam.zoom; }
  function axesTriad(g) {
    const ox = 46, oy = H - 40, len = 26;
    const lab = PLANE ? [["x", [1, 0, 0]], ["y", [0, 1, 0]]] : [["E", [1, 0, 0]], ["N", [0, 1, 0]], ["Up (−z)", [0, 0, 1]]];
    g.font = "11px sans-serif"; g.lineWidth = 1.5;
    for (const [name, v] of lab) {
      const x = ox + len * dot(v, Rt), y = oy - len * dot(v, Up);
      g.strokeStyle = "#444"; g.beginPath(); g.moveTo(ox, oy); g.lineTo(x, y); g.stroke(); g.fillStyle = "#333"; g.fillText(name, x + 3, y - 2);
    }
  }

  // --- error plots: curves cached, cursor drawn per frame ---
  // panels: {key, label, log, series: [{key, dash}], limits}: log scales for the error magnitudes,
  // a linear one (symmetric about 0, covering the limits ±limits[i]) for the unicycles' wheel forces
  const PANELS = D.panels, NP = PANELS.length;
  const ET = D.err.t, t0 = K ? D.t[0] : 0, t1 = K ? D.t[K - 1] : 1;
  const values = (pn, keep) => { const out = []; for (const sr of pn.series) for (const s of D.err[sr.key]) for (const v of s) if (v !== null && isFinite(v) && keep(v)) out.push(v); return out; };
  const ranges = PANELS.map((pn) => {
    if (!pn.log) {
      let m = 0; for (const v of values(pn, () => true)) m = Math.max(m, Math.abs(v));
      for (const l of pn.limits || []) if (l !== null && isFinite(l)) m = Math.max(m, Math.abs(l));
      if (!(m > 0)) m = 1;
      return { log: false, a: -1.08 * m, b: 1.08 * m };
    }
    let mn = Infinity, mx = -Infinity;
    const pos = values(pn, (v) => v > 0);
    if (!pos.length) return { log: false, a: 0, b: 1 };
    pos.sort((x, y) => x - y);
    // top: the largest value, but at most 1000 × the 98th percentile (a run that diverges in
    // its last samples keeps a readable axis; those samples are drawn at the top edge)
    mn = pos[0]; mx = Math.min(pos[pos.length - 1], 1e3 * pos[Math.floor(0.98 * (pos.length - 1))]);
    mn = Math.max(mn, mx * 1e-12);
    let a = Math.floor(Math.log10(mn)), b = Math.ceil(Math.log10(mx)); if (b <= a) b = a + 1;
    return { log: true, a, b };
  });
  let cache = null, PW = 1, PH = 1;
  const ML = 56, MR = 10, MT = 18, MB = 20;
  const px = (t) => ML + ((t - t0) / (t1 > t0 ? t1 - t0 : 1)) * (PW - ML - MR);
  const pbox = (j) => { const h = PH / NP; return [j * h + MT, h - MT - MB]; };
  const py = (j, v) => {
    const [top, hh] = pbox(j), r = ranges[j];
    if (v === null || !(r.log ? v > 0 : isFinite(v))) return null;
    const u = r.log ? (Math.log10(v) - r.a) / (r.b - r.a) : (v - r.a) / (r.b - r.a);
    return top + (1 - Math.min(1.05, Math.max(-0.05, u))) * hh;
  };
  function buildCache(dpr) {
    cache = document.createElement("canvas"); cache.width = plots.width; cache.height = plots.height;
    const g = cache.getContext("2d"); g.setTransform(dpr, 0, 0, dpr, 0, 0);
    g.fillStyle = "#ffffff"; g.fillRect(0, 0, PW, PH); g.font = "11px sans-serif";
    PANELS.forEach((pn, j) => {
      const [top, hh] = pbox(j), r = ranges[j], label = pn.label;
      g.strokeStyle = "#d0d6df"; g.lineWidth = 1; g.strokeRect(ML, top, PW - ML - MR, hh);
      g.fillStyle = "#222"; g.fillText(label, ML, top - 5);
      g.fillStyle = "#555";
      if (r.log) {
        const every = Math.max(1, Math.ceil((r.b - r.a) / 5));
        for (let d = r.a; d <= r.b; d += every) { const y = py(j, Math.pow(10, d)); g.strokeStyle = "#eceff4"; g.beginPath(); g.moveTo(ML, y); g.lineTo(PW - MR, y); g.stroke(); g.fillText("1e" + d, 6, y + 4); }
      } else {
        const ys = niceStep((r.b - r.a) / 4);
        for (let v = Math.ceil(r.a / ys) * ys; v <= r.b + 1e-9 * ys; v += ys) { const y = py(j, v); g.strokeStyle = v === 0 ? "#b8c0cc" : "#eceff4"; g.beginPath(); g.moveTo(ML, y); g.lineTo(PW - MR, y); g.stroke(); g.fillText(+v.toPrecision(4) + "", 6, y + 4); }
      }
      const xs = niceStep(Math.max(t1 - t0, 1e-9) / 6);
      for (let t = Math.ceil(t0 / xs) * xs; t <= t1 + 1e-9; t += xs) { const x = px(t); g.strokeStyle = "#eceff4"; g.beginPath(); g.moveTo(x, top); g.lineTo(x, top + hh); g.stroke(); g.fillStyle = "#555"; g.fillText(+t.toPrecision(6) + "", x - 6, top + hh + 13); }
      if (D.fault && isFinite(D.fault.time)) { const x = px(D.fault.time); g.strokeStyle = "#b3261e"; g.setLineDash([5, 4]); g.beginPath(); g.moveTo(x, top); g.lineTo(x, top + hh); g.stroke(); g.setLineDash([]); }
      g.save(); g.beginPath(); g.rect(ML, top, PW - ML - MR, hh); g.clip();
      (pn.limits || []).forEach((l, i) => { // limits ±l, dotted in the agent's colour
        if (l === null || !isFinite(l)) return;
        g.strokeStyle = hexA(D.colors[i], 0.8); g.lineWidth = 1; g.setLineDash([2, 3]);
        for (const v of [l, -l]) { const y = py(j, v); g.beginPath(); g.moveTo(ML, y); g.lineTo(PW - MR, y); g.stroke(); }
        g.setLineDash([]);
      });
      for (const sr of pn.series) D.err[sr.key].forEach((s, i) => {
        g.strokeStyle = D.colors[i]; g.lineWidth = N > 10 ? 0.8 : 1.4; g.setLineDash(sr.dash || []); g.beginPath(); let pen = false;
        for (let m = 0; m < s.length; m++) { const y = py(j, s[m]); if (y === null) { pen = false; continue; } const x = px(ET[m]); if (pen) g.lineTo(x, y); else { g.moveTo(x, y); pen = true; } }
        g.stroke(); g.setLineDash([]);
      });
      g.restore();
    });
    g.fillStyle = "#555"; g.fillText("t (s)", 8, PH - 6);
  }
  function drawPlots() {
    const [w, h, dpr, changed] = fit(plots); PW = w; PH = h;
    if (changed || !cache) buildCache(dpr);
    const g = pctx; g.setTransform(1, 0, 0, 1, 0, 0); g.drawImage(cache, 0, 0); g.setTransform(dpr, 0, 0, dpr, 0, 0);
    if (!K) return;
    const x = px(D.t[k]);
    PANELS.forEach((pn, j) => {
      const [top, hh] = pbox(j);
      g.strokeStyle = "#111"; g.lineWidth = 1; g.beginPath(); g.moveTo(x, top); g.lineTo(x, top + hh); g.stroke();
      for (const sr of pn.series) {
        const vals = D.ferr[sr.key][k];
        for (let i = 0; i < N; i++) { const y = py(j, vals[i]); if (y === null) continue; g.fillStyle = D.colors[i]; g.beginPath(); g.arc(x, y, 3, 0, 2 * Math.PI); g.fill(); }
      }
    });
  }

  // --- readout of the current values ---
  const fmt = (v) => (v === null || v === undefined ? "—" : Math.abs(v) >= 1e4 || (Math.abs(v) < 1e-3 && v !== 0) ? v.toExponential(2) : v.toFixed(4));
  const rbody = $("readout").querySelector("tbody"), cells = [];
  for (let i = 0; i < Math.min(N, 200); i++) {
    const tr = document.createElement("tr"), nm = document.createElement("td");
    nm.innerHTML = '<span class="sw"></span>'; nm.firstChild.style.cssText = "display:inline-block;width:9px;height:9px;margin-right:4px;background:" + D.colors[i];
    nm.appendChild(document.createTextNode(D.names[i])); tr.appendChild(nm);
    const row = []; for (let c = 0; c < D.readout.length; c++) { const td = document.createElement("td"); tr.appendChild(td); row.push(td); }
    rbody.appendChild(tr); cells.push(row);
  }
  function updateReadout() {
    if (!K) return;
    cells.forEach((row, i) => { D.readout.forEach((key, c) => { const src = D.ferr[key] || D[key]; row[c].textContent = fmt(src[k][i]); }); });
  }

  // --- legend ---
  const leg = $("legend");
  for (let i = 0; i < Math.min(N, 24); i++) { const s = document.createElement("span"); s.innerHTML = '<span class="sw"></span>'; s.firstChild.style.background = D.colors[i]; s.appendChild(document.createTextNode(D.names[i])); leg.appendChild(s); }
  if (N > 24) leg.appendChild(document.createTextNode(`… ${N - 24} more`));
  const gl = document.createElement("span"); gl.textContent = `grid ${+gridStep.toPrecision(3)} m`; leg.appendChild(gl);

  // --- time and playback ---
  function redraw() { drawView(); drawPlots(); }
  function setFrame(j, fromPlay) {
    j = Math.max(0, Math.min(K - 1, Math.round(Number(j)) || 0));
    k = j; slider.value = String(j);
    if (!fromPlay) simT = D.t[k];
    timeEl.textContent = K ? `t = ${D.t[k].toFixed(3)} s of ${D.t[K - 1].toFixed(3)} s (frame ${k + 1}/${K})` : "no samples";
    updateReadout(); redraw();
  }
  function tick(ts) {
    if (!playing) return;
    if (lastTs === null) lastTs = ts;
    simT += ((ts - lastTs) / 1000) * Number(speedSel.value); lastTs = ts;
    let j = k; while (j < K - 1 && D.t[j + 1] <= simT) j++;
    if (j !== k) setFrame(j, true);
    if (k >= K - 1) pause(); else requestAnimationFrame(tick);
  }
  function play() {
    if (playing || K < 2) return;
    if (k >= K - 1) setFrame(0);
    playing = true; simT = D.t[k]; lastTs = null;
    playBtn.textContent = "Pause"; playBtn.setAttribute("aria-pressed", "true");
    requestAnimationFrame(tick);
  }
  function pause() { playing = false; playBtn.textContent = "Play"; playBtn.setAttribute("aria-pressed", "false"); }
  playBtn.addEventListener("click", () => (playing ? pause() : play()));
  slider.addEventListener("input", () => setFrame(slider.value));
  trailsBox.addEventListener("change", redraw);
  $("reset-view").addEventListener("click", () => { Object.assign(cam, HOME); redraw(); });
  // orbit, zoom
  let drag = null;
  view.addEventListener("pointerdown", (ev) => { drag = [ev.clientX, ev.clientY]; view.setPointerCapture(ev.pointerId); view.classList.add("dragging"); });
  view.addEventListener("pointermove", (ev) => {
    if (!drag) return;
    cam.az += (ev.clientX - drag[0]) * 0.01; cam.el = Math.max(-1.55, Math.min(1.55, cam.el + (ev.clientY - drag[1]) * 0.01));
    drag = [ev.clientX, ev.clientY]; drawView();
  });
  const endDrag = () => { drag = null; view.classList.remove("dragging"); };
  view.addEventListener("pointerup", endDrag); view.addEventListener("pointercancel", endDrag);
  view.addEventListener("wheel", (ev) => { ev.preventDefault(); cam.zoom = Math.max(0.2, Math.min(20, cam.zoom * Math.exp(-ev.deltaY * 0.0015))); drawView(); }, { passive: false });
  view.addEventListener("dblclick", () => { Object.assign(cam, HOME); drawView(); });
  // seek from the error plots
  let seeking = false;
  const seek = (ev) => { const r = plots.getBoundingClientRect(), t = t0 + ((ev.clientX - r.left - ML) / Math.max(1, PW - ML - MR)) * (t1 - t0); let j = 0; while (j < K - 1 && D.t[j + 1] <= t) j++; if (j < K - 1 && t - D.t[j] > D.t[j + 1] - t) j++; setFrame(j); };
  plots.addEventListener("pointerdown", (ev) => { seeking = true; plots.setPointerCapture(ev.pointerId); seek(ev); });
  plots.addEventListener("pointermove", (ev) => { if (seeking) seek(ev); });
  plots.addEventListener("pointerup", () => { seeking = false; });
  document.addEventListener("keydown", (ev) => {
    if (ev.target && ["INPUT", "SELECT", "BUTTON"].includes(ev.target.tagName)) return;
    if (ev.key === " ") { ev.preventDefault(); playing ? pause() : play(); }
    else if (ev.key === "ArrowRight") setFrame(k + 1); else if (ev.key === "ArrowLeft") setFrame(k - 1);
  });
  if (window.ResizeObserver) new ResizeObserver(() => redraw()).observe(view); else window.addEventListener("resize", redraw);

  window.fleetformReport = {
    nframes: K, data: D, camera: cam,
    setFrame: (j) => { setFrame(j); return k; }, frame: () => k, time: () => D.t[k],
    play, pause, playing: () => playing,
    agentScreenPositions: () => { basis(); return P[k].map((p, i) => { if (!p) return null; const q = project(p); return { name: D.names[i], x: q[0], y: q[1] }; }); },
  };
  setFrame(0);
  document.body.dataset.ready = "1";
})();
