// flockd live view: one WebSocket (/ws) carrying hello, frame, event and reply messages
// (docs/live-view.md). Everything the page draws is built once per hello and then only
// updated in place, so that 50 drones at 10 Hz cost a few hundred attribute writes a frame.
'use strict';
(function () {
  const SVGNS = 'http://www.w3.org/2000/svg';
  const TRAIL_S = 3;          // trail length, in mission seconds
  const EVENTS_MAX = 200;     // the timeline keeps this many, newest first
  const PLOT_S = 60;          // the plots' window, in mission seconds
  const STALE_MS = 2000;      // no frame for this long on an open socket: say so
  const BACKOFF_MIN_MS = 500;
  const BACKOFF_MAX_MS = 8000;
  const CONNECT_TIMEOUT_MS = 5000;
  const FRAME_MS_KEEP = 200;  // flockdView.frameMs: the handling times of this many last frames
  const VIEW_W = 460;         // viewBox width of both views; heights follow the arena
  const SPEEDS = [0.25, 0.5, 1, 2, 4, 10];
  const PALETTE = ['#4fc3f7', '#ffb74d', '#81c784', '#f06292', '#ba68c8', '#fff176', '#4db6ac', '#e57373'];
  // Kinds worth a colour in the timeline; anything else is shown plain (new kinds appear
  // without a page update, the protocol says to ignore what we do not know).
  const BAD_KINDS = new Set(['lost', 'estop', 'left_arena', 'reshape_failed', 'battery_critical',
    'landing_unsafe', 'descent_unsafe', 'tracking_lost', 'arena_refused', 'refused', 'absent',
    'reshape_evasive']);
  const WARN_KINDS = new Set(['brace', 'reshape_deferred', 'landing_fallback', 'controller_warning',
    'battery', 'detach', 'preflight', 'descent_waiting', 'fault', 'reshape_replanned', 'link_back',
    'tracking']);
  const GOOD_KINDS = new Set(['reshape_settled', 'reshape_completed', 'unbrace', 'attach', 'landed']);

  const $ = (id) => document.getElementById(id);
  const body = document.body;
  const ui = {
    state: $('state'), t: $('t'), conn: $('conn'), frames: $('frames'), minSep: $('min-sep'),
    tick: $('tick-summary'), modeBadge: $('mode-badge'), token: $('token'), tokenHint: $('token-hint'),
    lastReply: $('last-reply'), events: $('events'), rows: $('drone-rows'), droneCount: $('drone-count'),
    top: $('top-view'), side: $('side-view'), arenaNote: $('arena-note'), retry: $('retry-text'),
    replay: $('replay'), seek: $('replay-seek'), speed: $('replay-speed'), replayT: $('replay-t'),
    airKey: $('air-key'),
  };

  // ---------------------------------------------------------------- small helpers
  // Writes go through a per-node cache: most values do not change between frames, and a
  // DOM write that changes nothing still costs style invalidation.
  function setAttr(node, name, value) {
    const c = node.__fv || (node.__fv = Object.create(null));
    if (c[name] !== value) { c[name] = value; node.setAttribute(name, value); }
  }
  function setText(node, value) {
    if (node.__ft !== value) { node.__ft = value; node.textContent = value; }
  }
  function make(ns, tag, attrs, parent, text) {
    const n = ns ? document.createElementNS(ns, tag) : document.createElement(tag);
    for (const k in attrs) n.setAttribute(k, attrs[k]);
    if (text !== undefined) n.textContent = text;
    if (parent) parent.appendChild(n);
    return n;
  }
  const el = (tag, attrs, parent, text) => make(null, tag, attrs, parent, text);
  const svg = (tag, attrs, parent, text) => make(SVGNS, tag, attrs, parent, text);
  const isNum = (v) => typeof v === 'number' && isFinite(v);
  const fmt = (v, d) => (isNum(v) ? v.toFixed(d) : '—');
  const vec3 = (v) => Array.isArray(v) && v.length >= 3 && v.every(isNum);
  const str = (v) => (v === null || v === undefined ? '' : String(v));
  const kv = (k, v) => `${k}=${typeof v === 'object' ? JSON.stringify(v).slice(0, 60) : isNum(v) && !Number.isInteger(v) ? +v.toFixed(3) : v}`;
  // A role or link state becomes a class name; the protocol leaves the set open ("...").
  const token_ = (v) => str(v || 'unknown').replace(/\s+/g, '-');

  // ---------------------------------------------------------------- state
  let ws = null;
  let connected = false;       // true from the hello until the socket closes
  let mode = null;             // 'live' | 'replay', from the hello
  let serverCommands = true;   // hello.commands
  let token = '';
  let nextId = 1;
  const pending = new Map();   // id -> {cmd, button}: a reply names only its id
  let backoff = BACKOFF_MIN_MS;
  let retryAt = 0;
  let retryTimer = null;
  let lastFrameAt = 0;
  let lastT = null;
  let scene = null;
  let rateHz = 10;
  let dMin = 0;
  let topP = null, sideP = null;   // projections
  let layers = null;               // {top: {...}, side: {...}}
  const drones = new Map();        // name -> record
  let keepOuts = [];               // pooled {top, side} circles
  let vcMarks = null;
  let seekDragging = false;
  let seekAt = 0;                  // last time the operator touched the slider
  let refusal = '';                // the server's error line, shown until a hello

  const flockdView = { frames: 0, lastFrame: null, frameMs: [], send: send };
  window.flockdView = flockdView;

  // ---------------------------------------------------------------- geometry
  // World metres -> viewBox units, with v (y or z) pointing up as on a plan.
  class Projection {
    constructor(uMin, uMax, vMin, vMax, pad) {
      this.k = VIEW_W / (uMax - uMin + 2 * pad);
      this.u0 = uMin - pad;
      this.v1 = vMax + pad;
      this.w = VIEW_W;
      this.h = (vMax - vMin + 2 * pad) * this.k;
    }
    x(u) { return (u - this.u0) * this.k; }
    y(v) { return (this.v1 - v) * this.k; }
    len(d) { return d * this.k; }
  }
  const f1 = (v) => v.toFixed(1);

  function sceneBounds(sc) {
    const a = sc.arena || {};
    if (vec3(a.min) && vec3(a.max)) return { min: a.min.slice(), max: a.max.slice() };
    // No arena: frame whatever the scene names, so a config without one still draws.
    const pts = [];
    for (const d of sc.drones || []) { if (vec3(d.home)) pts.push(d.home); if (vec3(d.pad)) pts.push(d.pad); }
    for (const p of sc.vc_path || []) if (vec3(p)) pts.push(p);
    if (!pts.length) return { min: [-2, -2, 0], max: [2, 2, 2] };
    const min = [0, 1, 2].map((i) => Math.min(...pts.map((p) => p[i])) - 0.5);
    const max = [0, 1, 2].map((i) => Math.max(...pts.map((p) => p[i])) + 0.5);
    min[2] = Math.min(min[2], 0);
    max[2] = Math.max(max[2], 1);
    return { min, max };
  }

  function gridStep(span) {
    for (const s of [0.1, 0.25, 0.5, 1, 2, 5, 10, 20]) if (span / s <= 12) return s;
    return 50;
  }

  // ---------------------------------------------------------------- scene (once per hello)
  function buildView(root, proj, box, ui_, vi) {
    // ui_/vi: which world axes (0 x, 1 y, 2 z) this view shows across and up.
    root.textContent = '';
    root.setAttribute('viewBox', `0 0 ${f1(proj.w)} ${f1(proj.h)}`);
    const L = {};
    for (const name of ['grid', 'arena', 'obstacles', 'pads', 'path', 'keepouts', 'trails', 'refs',
      'markers', 'labels', 'vc']) L[name] = svg('g', { class: 'layer-' + name }, root);
    const u0 = box.min[ui_], u1 = box.max[ui_], v0 = box.min[vi], v1 = box.max[vi];
    const step = gridStep(Math.max(u1 - u0, v1 - v0));
    const axisNames = ['x', 'y', 'z'];
    for (let u = Math.ceil(u0 / step) * step; u <= u1 + 1e-9; u += step) {
      svg('line', { class: 'grid', x1: f1(proj.x(u)), x2: f1(proj.x(u)), y1: f1(proj.y(v0)), y2: f1(proj.y(v1)) }, L.grid);
      svg('text', { class: 'tick-label', x: f1(proj.x(u)), y: f1(proj.y(v0) + 13), 'text-anchor': 'middle' }, L.grid, +u.toFixed(2));
    }
    for (let v = Math.ceil(v0 / step) * step; v <= v1 + 1e-9; v += step) {
      svg('line', { class: 'grid', x1: f1(proj.x(u0)), x2: f1(proj.x(u1)), y1: f1(proj.y(v)), y2: f1(proj.y(v)) }, L.grid);
      svg('text', { class: 'tick-label', x: f1(proj.x(u0) - 5), y: f1(proj.y(v) + 4), 'text-anchor': 'end' }, L.grid, +v.toFixed(2));
    }
    svg('text', { class: 'axis-label', x: f1(proj.x(u1)), y: f1(proj.y(v0) + 26), 'text-anchor': 'end' }, L.grid, axisNames[ui_] + ' →');
    svg('text', { class: 'axis-label', x: f1(proj.x(u0) + 4), y: f1(proj.y(v1) - 6) }, L.grid, '↑ ' + axisNames[vi]);
    return L;
  }

  function rectFor(proj, u0, v0, u1, v1, attrs, parent) {
    const a = Object.assign({
      x: f1(proj.x(Math.min(u0, u1))), y: f1(proj.y(Math.max(v0, v1))),
      width: f1(proj.len(Math.abs(u1 - u0))), height: f1(proj.len(Math.abs(v1 - v0))),
    }, attrs);
    return svg('rect', a, parent);
  }

  function drawArena(sc, box) {
    const a = sc.arena || {};
    const m = isNum(a.margin) ? a.margin : 0;
    const T = layers.top, S = layers.side;
    const [x0, y0, z0] = box.min, [x1, y1, z1] = box.max;
    rectFor(topP, x0, y0, x1, y1, { class: 'arena-box' }, T.arena);
    rectFor(sideP, x0, z0, x1, z1, { class: 'arena-box-side' }, S.arena);
    if (m > 0 && x1 - x0 > 2 * m && y1 - y0 > 2 * m) {
      rectFor(topP, x0 + m, y0 + m, x1 - m, y1 - m, { class: 'arena-margin' }, T.arena);
      rectFor(sideP, x0 + m, z0, x1 - m, z1 - m, { class: 'arena-margin' }, S.arena);
    }
    if (Array.isArray(a.polygon) && a.polygon.length >= 3) {
      const pts = a.polygon.filter((p) => Array.isArray(p) && isNum(p[0]) && isNum(p[1]))
        .map((p) => `${f1(topP.x(p[0]))},${f1(topP.y(p[1]))}`).join(' ');
      svg('polygon', { class: 'arena-polygon', points: pts }, T.arena);
    }
    setText(ui.arenaNote, a.default ? 'default arena (none configured)' : '');
    for (const o of Array.isArray(a.obstacles) ? a.obstacles : []) drawObstacle(o, m, box);
  }

  function drawObstacle(o, m, box) {
    const T = layers.top, S = layers.side;
    const name = str(o.name);
    const zlo = vec3(o.min) ? o.min[2] : box.min[2];
    const zhi = vec3(o.max) ? o.max[2] : box.max[2];
    let cx, cy, below;   // the label's place: inside a big shape, under a small one
    if (o.kind === 'cylinder' && Array.isArray(o.center) && isNum(o.radius)) {
      [cx, cy] = o.center;
      below = topP.len(o.radius) + 11;
      const r = o.radius;
      if (m > 0) svg('circle', { class: 'obstacle-margin', cx: f1(topP.x(cx)), cy: f1(topP.y(cy)), r: f1(topP.len(r + m)) }, T.obstacles);
      svg('circle', { class: 'obstacle', 'data-name': name, 'data-kind': 'cylinder', cx: f1(topP.x(cx)), cy: f1(topP.y(cy)), r: f1(topP.len(r)) }, T.obstacles);
      rectFor(sideP, cx - r, zlo, cx + r, zhi, { class: 'obstacle-side', 'data-name': name }, S.obstacles);
    } else if (vec3(o.min) && vec3(o.max)) {
      const [a0, b0] = o.min, [a1, b1] = o.max;
      cx = (a0 + a1) / 2; cy = (b0 + b1) / 2;
      below = topP.len(a1 - a0) > 6 * name.length + 6 && topP.len(b1 - b0) > 14 ? 4 : topP.len(b1 - b0) / 2 + 11;
      if (m > 0) rectFor(topP, a0 - m, b0 - m, a1 + m, b1 + m, { class: 'obstacle-margin', rx: f1(topP.len(m)) }, T.obstacles);
      rectFor(topP, a0, b0, a1, b1, { class: 'obstacle', 'data-name': name, 'data-kind': str(o.kind) }, T.obstacles);
      rectFor(sideP, a0, zlo, a1, zhi, { class: 'obstacle-side', 'data-name': name }, S.obstacles);
    } else {
      return;
    }
    svg('text', { class: 'obstacle-label', x: f1(topP.x(cx)), y: f1(topP.y(cy) + below), 'text-anchor': 'middle' }, T.obstacles, name);
  }

  function drawPath(sc) {
    const path = (sc.vc_path || []).filter(vec3);
    if (path.length < 2) return;
    svg('polyline', { class: 'vc-path', points: path.map((p) => `${f1(topP.x(p[0]))},${f1(topP.y(p[1]))}`).join(' ') }, layers.top.path);
    svg('polyline', { class: 'vc-path', points: path.map((p) => `${f1(sideP.x(p[0]))},${f1(sideP.y(p[2]))}`).join(' ') }, layers.side.path);
  }

  function drawVc() {
    const mk = (L) => {
      const g = svg('g', { class: 'vc-marker', visibility: 'hidden' }, L.vc);
      svg('line', { x1: -7, y1: 0, x2: 7, y2: 0 }, g);
      svg('line', { x1: 0, y1: -7, x2: 0, y2: 7 }, g);
      svg('circle', { r: 4 }, g);
      return g;
    };
    const top = mk(layers.top);
    const yaw = svg('line', { class: 'vc-yaw', x1: 0, y1: 0, x2: 18, y2: 0 }, top);
    vcMarks = { top, side: mk(layers.side), yaw };
  }

  function makeDrone(d) {
    const name = str(d.name);
    const rec = { name, trail: [] };
    const mkView = (L, labelled) => {
      const v = {
        trail: svg('polyline', { class: 'trail', points: '' }, L.trails),
        ref: svg('circle', { class: 'drone-ref', 'data-name': name, r: 4.5, visibility: 'hidden' }, L.refs),
        marker: svg('circle', { class: 'drone-marker', 'data-name': name, r: 5.5, visibility: 'hidden' }, L.markers),
      };
      v.title = svg('title', {}, v.marker, name);
      if (labelled) v.label = svg('text', { class: 'drone-label', visibility: 'hidden' }, L.labels, name);
      return v;
    };
    rec.top = mkView(layers.top, true);
    rec.side = mkView(layers.side, false);
    // Pads are drawn with their drone because the scene gives them per drone.
    if (vec3(d.pad)) {
      const s = topP.len(0.14);
      svg('rect', { class: 'pad', x: f1(topP.x(d.pad[0]) - s / 2), y: f1(topP.y(d.pad[1]) - s / 2), width: f1(s), height: f1(s) }, layers.top.pads);
      svg('line', { class: 'pad', x1: f1(sideP.x(d.pad[0] - 0.08)), x2: f1(sideP.x(d.pad[0] + 0.08)), y1: f1(sideP.y(d.pad[2])), y2: f1(sideP.y(d.pad[2])) }, layers.side.pads);
    }
    makeRow(rec, d);
    drones.set(name, rec);
    return rec;
  }

  function makeRow(rec, d) {
    const tr = el('tr', { class: 'drone-row', 'data-name': rec.name, 'data-role': '', 'data-link': '',
      'data-x': '', 'data-y': '', 'data-z': '', 'data-ref-x': '', 'data-ref-y': '', 'data-ref-z': '' }, ui.rows);
    // Each cell's content sits in a size-contained box (style.css, .c): a changed number
    // then re-lays out that box only, not the whole table, which matters at 50 rows × 10 Hz.
    const td = (cls) => el('div', { class: cls ? 'c ' + cls : 'c' }, el('td', {}, tr));
    const nameCell = td('name');
    el('span', { class: 'swatch' }, nameCell, '');
    nameCell.appendChild(document.createTextNode(rec.name));
    const c = { radio: td('num'), role: el('span', { class: 'badge' }, td()), link: el('span', { class: 'badge' }, td()),
      ack: td('num'), lat: td('num'), vbat: td('num'), track: td(), pos: td('num pos'), err: td('num') };
    setText(c.radio, str(d.radio) || '—');
    const act = el('td', { class: 'actions-col' }, tr);
    el('button', { type: 'button', class: 'small', 'data-cmd': 'detach', 'data-drone': rec.name, title: 'take ' + rec.name + ' out of the formation' }, act, 'detach');
    el('button', { type: 'button', class: 'small', 'data-cmd': 'attach', 'data-drone': rec.name, title: 'bring ' + rec.name + ' (back) into the formation' }, act, 'attach');
    // Hovering a row finds its drone in a crowded view.
    tr.addEventListener('mouseenter', () => { rec.top.marker.classList.add('hl'); rec.side.marker.classList.add('hl'); });
    tr.addEventListener('mouseleave', () => { rec.top.marker.classList.remove('hl'); rec.side.marker.classList.remove('hl'); });
    rec.row = tr;
    rec.cells = c;
  }

  function buildScene(sc) {
    scene = sc && typeof sc === 'object' ? sc : {};
    dMin = isNum(scene.d_min) ? scene.d_min : 0;
    const box = sceneBounds(scene);
    const span = Math.max(box.max[0] - box.min[0], box.max[1] - box.min[1], box.max[2] - box.min[2]);
    const pad = Math.max(0.35, 0.08 * span);
    topP = new Projection(box.min[0], box.max[0], box.min[1], box.max[1], pad);
    sideP = new Projection(box.min[0], box.max[0], box.min[2], box.max[2], pad);
    layers = { top: buildView(ui.top, topP, box, 0, 1), side: buildView(ui.side, sideP, box, 0, 2) };
    drones.clear();
    keepOuts = [];
    ui.rows.textContent = '';
    drawArena(scene, box);
    drawPath(scene);
    drawVc();
    for (const d of Array.isArray(scene.drones) ? scene.drones : []) if (d) makeDrone(d);
    setText(ui.droneCount, drones.size + ' in the scene');
    resetHistory();
    updateCommandState();
    if (isNum(scene.duration)) setAttr(ui.seek, 'max', String(scene.duration));
    fitViews();
  }

  // The views column is as wide as the two views need at the height the window gives
  // them, and each view gets height in proportion to its arena's aspect: no letterboxing,
  // and the table on the right gets every pixel the views do not use.
  function fitViews() {
    if (!topP) return;
    const main = $('main'), views = $('views');
    const tp = ui.top.parentNode, sp = ui.side.parentNode;
    tp.style.flexGrow = String(topP.h);
    sp.style.flexGrow = String(sideP.h);
    const chrome = views.clientHeight - ui.top.clientHeight - ui.side.clientHeight;
    const want = ((views.clientHeight - chrome) * VIEW_W) / (topP.h + sideP.h) + 2;
    const w = Math.max(360, Math.min(want, main.clientWidth * 0.46));
    main.style.setProperty('--views-w', Math.round(w) + 'px');
    // The drone table is as tall as its rows, up to half the column: its box has a fixed
    // size (style.css: contained), so it is set here, once per scene or resize.
    const panel = ui.rows.closest('.table-panel'), scroller = panel.querySelector('.table-scroll');
    const row = ui.rows.firstElementChild;
    const need = panel.offsetHeight - scroller.clientHeight + ui.rows.parentNode.tHead.offsetHeight +
      (row ? row.offsetHeight * ui.rows.childElementCount : 24) + 2;
    panel.style.height = Math.round(Math.min(need, $('side').clientHeight * 0.5)) + 'px';
  }
  // The main area changes size with the window and with the notices above it.
  new ResizeObserver(() => fitViews()).observe($('main'));

  // ---------------------------------------------------------------- frames
  function updateDrone(rec, d, t) {
    const p = vec3(d.p) ? d.p : null;
    const ref = vec3(d.ref) ? d.ref : null;
    const role = token_(d.role), link = token_(d.link);
    const tr = rec.row;
    setAttr(tr, 'data-role', str(d.role));
    setAttr(tr, 'data-link', str(d.link));
    setAttr(tr, 'data-x', p ? String(p[0]) : '');
    setAttr(tr, 'data-y', p ? String(p[1]) : '');
    setAttr(tr, 'data-z', p ? String(p[2]) : '');
    setAttr(tr, 'data-ref-x', ref ? String(ref[0]) : '');
    setAttr(tr, 'data-ref-y', ref ? String(ref[1]) : '');
    setAttr(tr, 'data-ref-z', ref ? String(ref[2]) : '');

    const c = rec.cells;
    setText(c.role, str(d.role) || '—');
    setAttr(c.role, 'class', 'badge role-' + role);
    setText(c.link, str(d.link) || '—');
    setAttr(c.link, 'class', 'badge link-' + link);
    if (d.radio !== undefined) setText(c.radio, str(d.radio) || '—');
    setText(c.ack, isNum(d.ack) ? (d.ack * 100).toFixed(0) + ' %' : '—');
    setText(c.lat, fmt(d.lat_ms, 1));
    setText(c.vbat, fmt(d.vbat, 2));
    // Colours at the documented default levels (battery.warning_v 3.4, critical_v 3.2).
    setAttr(c.vbat, 'class', 'c num' + (isNum(d.vbat) ? (d.vbat < 3.2 ? ' bad' : d.vbat < 3.4 ? ' warn' : '') : ''));
    setText(c.track, d.track === null || d.track === undefined ? '—' : str(d.track));
    setAttr(c.track, 'class', d.track && d.track !== 'ok' && d.track !== 'tracked' ? 'c warn' : 'c');
    // Sign-padded so the columns line up; a value that rounds to zero shows no "-0.00".
    setText(c.pos, p ? p.map((v) => { const r = v.toFixed(2); return r === '-0.00' ? ' 0.00' : (v < 0 ? '' : ' ') + r; }).join(' ') : '—');
    const err = p && ref ? Math.hypot(p[0] - ref[0], p[1] - ref[1], p[2] - ref[2]) : null;
    setText(c.err, fmt(err, 3));
    const errBad = dMin > 0 ? dMin / 2 : 0.2;
    setAttr(c.err, 'class', 'c num' + (err === null ? '' : err > errBad ? ' bad' : err > 0.1 ? ' warn' : ''));

    // Trail: a bounded list of recent positions, kept already projected (as the polyline's
    // "x,y" text for each view) so that a frame formats each position once, not 30 times.
    const tr_ = rec.trail;
    if (p && isNum(t)) {
      const q = [t, f1(topP.x(p[0])) + ',' + f1(topP.y(p[1])), f1(sideP.x(p[0])) + ',' + f1(sideP.y(p[2]))];
      const last = tr_[tr_.length - 1];
      if (last && last[0] === t) tr_[tr_.length - 1] = q;
      else tr_.push(q);
    }
    const cap = Math.max(8, Math.ceil(TRAIL_S * rateHz * 1.5));
    while (tr_.length && (tr_.length > cap || (isNum(t) && tr_[0][0] < t - TRAIL_S))) tr_.shift();

    const cls = `drone-marker role-${role} link-${link}`;
    for (const [v, proj, vi, ti] of [[rec.top, topP, 1, 1], [rec.side, sideP, 2, 2]]) {
      setAttr(v.marker, 'class', cls);
      setAttr(v.trail, 'class', 'trail role-' + role);
      if (p) {
        const x = f1(proj.x(p[0])), y = f1(proj.y(p[vi]));
        setAttr(v.marker, 'cx', x); setAttr(v.marker, 'cy', y);
        setAttr(v.marker, 'visibility', 'visible');
        if (v.label) {
          setAttr(v.label, 'x', f1(proj.x(p[0]) + 8)); setAttr(v.label, 'y', f1(proj.y(p[vi]) - 6));
          setAttr(v.label, 'visibility', 'visible');
          setAttr(v.label, 'class', 'drone-label role-' + role);
        }
      } else {
        setAttr(v.marker, 'visibility', 'hidden');
        if (v.label) setAttr(v.label, 'visibility', 'hidden');
      }
      if (ref) {
        setAttr(v.ref, 'cx', f1(proj.x(ref[0]))); setAttr(v.ref, 'cy', f1(proj.y(ref[vi])));
        setAttr(v.ref, 'visibility', 'visible');
      } else {
        setAttr(v.ref, 'visibility', 'hidden');
      }
      let pts = '';
      for (const q of tr_) pts += q[ti] + ' ';
      setAttr(v.trail, 'points', pts);
    }
    const tip = `${rec.name} · ${str(d.role)} · link ${str(d.link)}`;
    setText(rec.top.title, tip); setText(rec.side.title, tip);
  }

  function updateKeepOuts(list) {
    const kos = Array.isArray(list) ? list.filter((k) => k && vec3(k.c) && isNum(k.r)) : [];
    while (keepOuts.length < kos.length) {
      keepOuts.push({
        top: svg('circle', { class: 'keep-out' }, layers.top.keepouts),
        side: svg('circle', { class: 'keep-out-side' }, layers.side.keepouts),
      });
    }
    // Surplus circles leave the DOM, so that `.keep-out` counts exactly the frame's keep-outs.
    while (keepOuts.length > kos.length) {
      const k = keepOuts.pop();
      k.top.remove(); k.side.remove();
    }
    kos.forEach((k, i) => {
      const e = keepOuts[i];
      setAttr(e.top, 'cx', f1(topP.x(k.c[0]))); setAttr(e.top, 'cy', f1(topP.y(k.c[1])));
      setAttr(e.top, 'r', f1(topP.len(k.r)));
      setAttr(e.side, 'cx', f1(sideP.x(k.c[0]))); setAttr(e.side, 'cy', f1(sideP.y(k.c[2])));
      setAttr(e.side, 'r', f1(sideP.len(k.r)));
    });
  }

  function updateVc(vc) {
    if (!vcMarks) return;
    const p = vc && vec3(vc.p) ? vc.p : null;
    const vis = p ? 'visible' : 'hidden';
    setAttr(vcMarks.top, 'visibility', vis);
    setAttr(vcMarks.side, 'visibility', vis);
    if (!p) return;
    setAttr(vcMarks.top, 'transform', `translate(${f1(topP.x(p[0]))},${f1(topP.y(p[1]))})`);
    setAttr(vcMarks.side, 'transform', `translate(${f1(sideP.x(p[0]))},${f1(sideP.y(p[2]))})`);
    // SVG y points down, so a positive (counter-clockwise) yaw is a negative rotation.
    setAttr(vcMarks.yaw, 'transform', isNum(vc.yaw) ? `rotate(${(-vc.yaw).toFixed(1)})` : '');
    setAttr(vcMarks.yaw, 'visibility', isNum(vc.yaw) ? 'visible' : 'hidden');
  }

  function onFrame(f) {
    flockdView.frames += 1;
    flockdView.lastFrame = f;
    lastFrameAt = Date.now();
    const n = String(flockdView.frames);
    setAttr(ui.frames, 'data-count', n);
    setText(ui.frames, n);
    setText(ui.state, str(f.state) || '—');
    setAttr(ui.state, 'data-state', str(f.state));
    setText(ui.t, isNum(f.t) ? f.t.toFixed(2) : '—');
    // Time running backwards is a seek (replay) or a new flight: old trails and plots lie.
    if (isNum(f.t)) {
      if (lastT !== null && f.t < lastT - 1e-6) resetHistory();
      lastT = f.t;
    }
    if (!layers) buildScene({});
    for (const d of Array.isArray(f.drones) ? f.drones : []) {
      if (!d || d.name === undefined) continue;
      const rec = drones.get(str(d.name)) || makeDrone({ name: d.name, radio: d.radio });
      updateDrone(rec, d, f.t);
    }
    updateKeepOuts(f.keep_outs);
    updateVc(f.vc);
    updateMinSep(f.min_sep);
    updateTick(f.tick);
    if (isNum(f.t)) {
      if (f.tick) { tickPlot.push('p99', f.t, f.tick.p99_ms); tickPlot.push('max', f.t, f.tick.max_ms); }
      for (const r of Array.isArray(f.radios) ? f.radios : []) {
        if (!r) continue;
        // The frame gives air as a share; the status reply's object form is taken too.
        const air = isNum(r.air) ? r.air : r.air && isNum(r.air.used) ? r.air.used : null;
        airPlot.push('r' + str(r.id), f.t, air, 'dongle ' + str(r.id));
      }
      schedulePlots();
    }
    if (f.replay) applyReplayState(f.replay);
    if (mode === 'replay' && isNum(f.t) && !seekDragging) {
      setText(ui.replayT, replayLabel(f.t));
      if (Date.now() - seekAt > 400) ui.seek.value = String(f.t);
    }
    updateConnText();
  }

  function updateMinSep(ms) {
    if (!ms || !isNum(ms.distance)) { setText(ui.minSep, '—'); setAttr(ui.minSep, 'class', ''); return; }
    const pair = Array.isArray(ms.pair) ? ' ' + ms.pair.join('–') : '';
    const at = isNum(ms.t) ? ` @${ms.t.toFixed(1)} s` : '';
    setText(ui.minSep, `${ms.distance.toFixed(3)} m${pair}${at}`);
    setAttr(ui.minSep, 'class', dMin > 0 && ms.distance < dMin ? 'bad' : '');
  }

  function updateTick(tk) {
    if (!tk) { setText(ui.tick, '—'); return; }
    const missed = isNum(tk.missed) ? ` · missed ${tk.missed}` : '';
    setText(ui.tick, `${fmt(tk.p99_ms, 2)} / ${fmt(tk.max_ms, 2)} ms${missed}`);
  }

  function resetHistory() {
    for (const rec of drones.values()) rec.trail.length = 0;
    tickPlot.clear();
    airPlot.clear();
    schedulePlots();
    lastT = null;
  }

  // ---------------------------------------------------------------- plots
  // A strip chart over the last PLOT_S mission seconds; drawn on the next animation frame,
  // so bursts of frames cost one redraw.
  class StripChart {
    constructor(canvas, opts) {
      this.c = canvas;
      this.ctx = canvas.getContext('2d');
      this.o = opts;
      this.series = new Map();
      this.tNow = null;
      this.w = 0; this.h = 0;
      new ResizeObserver((entries) => {
        const r = entries[entries.length - 1].contentRect;
        this.w = Math.floor(r.width); this.h = Math.floor(r.height);
        schedulePlots();
      }).observe(canvas);
    }
    clear() { this.series.clear(); this.tNow = null; }
    push(key, t, v, label) {
      let s = this.series.get(key);
      if (!s) {
        s = { label: label || key, color: this.o.colors[key] || PALETTE[this.series.size % PALETTE.length], pts: [] };
        this.series.set(key, s);
        if (this.o.onNewSeries) this.o.onNewSeries(this);
      }
      const pts = s.pts;
      const val = isNum(v) ? v : null;
      if (pts.length && pts[pts.length - 1][0] === t) pts[pts.length - 1][1] = val;
      else pts.push([t, val]);
      while (pts.length > 4000 || (pts.length && pts[0][0] < t - PLOT_S)) pts.shift();
      if (this.tNow === null || t > this.tNow) this.tNow = t;
    }
    draw() {
      const c = this.c, ctx = this.ctx;
      const dpr = window.devicePixelRatio || 1;
      // The size comes from a ResizeObserver: reading clientWidth here would force a
      // layout of the frame's DOM changes inside this callback.
      const w = this.w, h = this.h;
      if (!w || !h) return;
      if (c.width !== Math.round(w * dpr) || c.height !== Math.round(h * dpr)) {
        c.width = Math.round(w * dpr); c.height = Math.round(h * dpr);
      }
      ctx.setTransform(dpr, 0, 0, dpr, 0, 0);
      ctx.clearRect(0, 0, w, h);
      const L = 38, R = 8, T = 8, B = 18;
      const pw = w - L - R, ph = h - T - B;
      ctx.font = '10px ui-monospace, "DejaVu Sans Mono", monospace';
      const tmax = this.tNow === null ? PLOT_S : this.tNow, tmin = tmax - PLOT_S;
      let vmax = 0, any = false;
      for (const s of this.series.values()) for (const [, v] of s.pts) if (v !== null) { any = true; if (v > vmax) vmax = v; }
      const top = niceCeil(Math.max(this.o.minTop, vmax * 1.1));
      const X = (t) => L + ((t - tmin) / PLOT_S) * pw;
      const Y = (v) => T + ph - (Math.min(v, top) / top) * ph;
      ctx.strokeStyle = '#243041'; ctx.fillStyle = '#7d8ea3'; ctx.lineWidth = 1;
      ctx.textAlign = 'right'; ctx.textBaseline = 'middle';
      for (let i = 0; i <= 4; i++) {
        const v = (top * i) / 4, y = Math.round(Y(v)) + 0.5;
        ctx.beginPath(); ctx.moveTo(L, y); ctx.lineTo(L + pw, y); ctx.stroke();
        ctx.fillText(trimNum(v), L - 4, y);
      }
      ctx.textAlign = 'center'; ctx.textBaseline = 'top';
      for (let s = 0; s <= PLOT_S; s += 15) ctx.fillText(s === PLOT_S ? 'now' : `−${PLOT_S - s}s`, X(tmin + s), T + ph + 4);
      for (const g of this.o.guides || []) {
        if (g > top) continue;
        ctx.strokeStyle = '#8a5a2b'; ctx.setLineDash([4, 3]);
        ctx.beginPath(); ctx.moveTo(L, Y(g)); ctx.lineTo(L + pw, Y(g)); ctx.stroke();
        ctx.setLineDash([]);
      }
      ctx.lineWidth = 1.6; ctx.lineJoin = 'round';
      for (const s of this.series.values()) {
        ctx.strokeStyle = s.color;
        ctx.beginPath();
        let pen = false;
        for (const [t, v] of s.pts) {
          if (v === null) { pen = false; continue; }
          if (pen) ctx.lineTo(X(t), Y(v)); else { ctx.moveTo(X(t), Y(v)); pen = true; }
        }
        ctx.stroke();
      }
      if (!any) {
        ctx.fillStyle = '#5f6f84'; ctx.textAlign = 'center'; ctx.textBaseline = 'middle';
        ctx.font = '12px system-ui, sans-serif';
        ctx.fillText(this.o.empty, L + pw / 2, T + ph / 2);
      }
    }
  }
  function niceCeil(v) {
    const e = Math.pow(10, Math.floor(Math.log10(v)));
    for (const m of [1, 2, 2.5, 5, 10]) if (m * e >= v - 1e-12) return m * e;
    return 10 * e;
  }
  const trimNum = (v) => String(+v.toFixed(3));

  const tickPlot = new StripChart($('plot-tick'), {
    minTop: 1, colors: { p99: '#4fc3f7', max: '#ef5350' }, empty: 'no tick data (replay or not started)',
  });
  const airPlot = new StripChart($('plot-air'), {
    minTop: 1, guides: [0.85], colors: {}, empty: 'no air data',
    onNewSeries: (chart) => {
      ui.airKey.textContent = '';
      for (const s of chart.series.values()) {
        const i = el('i', {}, ui.airKey);
        i.style.background = s.color;
        ui.airKey.appendChild(document.createTextNode(s.label.replace('dongle ', '#') + ' '));
      }
    },
  });
  let plotQueued = false;
  function schedulePlots() {
    if (plotQueued) return;
    plotQueued = true;
    requestAnimationFrame(() => { plotQueued = false; tickPlot.draw(); airPlot.draw(); });
  }

  // ---------------------------------------------------------------- events
  function eventSeverity(e) {
    if (e.kind === 'link' || e.kind === 'radio') {
      if (e.to === 'lost' || e.to === 'closed') return 'bad';
      if (e.to === 'ok' || e.to === 'running') return 'good';
      return 'warn';
    }
    if (e.kind === 'battery') return e.to === 'critical' ? 'bad' : e.to === 'ok' ? 'good' : 'warn';
    if (BAD_KINDS.has(e.kind)) return 'bad';
    if (WARN_KINDS.has(e.kind)) return 'warn';
    if (GOOD_KINDS.has(e.kind)) return 'good';
    return 'info';
  }

  // The fields every kind shares come first in a fixed order; the rest follow as key=value,
  // so a kind this page has never heard of still says what it carries.
  function eventText(e) {
    const parts = [];
    const used = new Set(['type', 't', 'kind']);
    if (e.drone !== undefined && e.drone !== null) {
      parts.push(str(e.drone) + (e.radio !== undefined && e.radio !== null ? ` (radio ${e.radio})` : ''));
      used.add('radio');
    } else if (e.radio !== undefined && e.radio !== null) {
      parts.push('radio ' + e.radio + (e.serial ? ` ${e.serial}` : ''));
      used.add('radio'); used.add('serial');
    }
    used.add('drone');
    if (e.from !== undefined || e.to !== undefined) {
      parts.push(e.from !== undefined ? `${str(e.from)} → ${str(e.to)}` : `→ ${str(e.to)}`);
      used.add('from'); used.add('to');
    }
    for (const k of ['detail', 'reason']) if (e[k] !== undefined && e[k] !== null && e[k] !== '') { parts.push(str(e[k])); used.add(k); }
    for (const k of Object.keys(e)) {
      if (used.has(k)) continue;
      const v = e[k];
      if (v === null || v === undefined) continue;
      parts.push(kv(k, v));
    }
    return parts.join(' · ');
  }

  function onEvent(e) {
    const kind = str(e.kind) || 'event';
    const li = el('li', { 'data-kind': kind, class: 'sev-' + eventSeverity(e) });
    el('span', { class: 'ev-t mono' }, li, isNum(e.t) ? e.t.toFixed(2) : new Date().toLocaleTimeString());
    el('span', { class: 'ev-kind' }, li, kind);
    const text = eventText(e);
    el('span', { class: 'ev-text', title: text }, li, text);
    ui.events.insertBefore(li, ui.events.firstChild);
    while (ui.events.childElementCount > EVENTS_MAX) ui.events.lastElementChild.remove();
  }

  // ---------------------------------------------------------------- commands and replies
  // The test hook and every button go through here. A missing id is added so that the
  // reply can be matched; in live mode a missing token is added too (an explicit "token"
  // key, even empty, is sent as given, so a test can check `forbidden`).
  function send(obj) {
    if (!obj || typeof obj !== 'object' || !ws || ws.readyState !== WebSocket.OPEN) return null;
    const msg = Object.assign({}, obj);
    if (msg.id === undefined) msg.id = nextId++;
    if (mode !== 'replay' && !('token' in msg) && token) msg.token = token;
    pending.set(msg.id, { cmd: str(msg.cmd), button: null });
    ws.send(JSON.stringify(msg));
    return msg.id;
  }

  function command(cmd, args, button) {
    const id = send(Object.assign({ cmd }, args || {}));
    if (id === null) { showLocalFailure(cmd, 'not connected'); return; }
    if (button) { pending.get(id).button = button; button.classList.add('busy'); }
  }

  function showLocalFailure(cmd, why) {
    setAttr(ui.lastReply, 'data-ok', 'false');
    setAttr(ui.lastReply, 'data-code', 'not_sent');
    setAttr(ui.lastReply, 'data-cmd', cmd);
    setText(ui.lastReply, `${cmd}: not sent — ${why}`);
  }

  function resultSummary(r) {
    if (!r || typeof r !== 'object') return '';
    const bits = [];
    for (const k of Object.keys(r)) {
      const v = r[k];
      if (v === null || typeof v === 'object') continue;
      bits.push(kv(k, v));
      if (bits.length >= 4) break;
    }
    return bits.length ? ' · ' + bits.join(' ') : '';
  }

  // The token shown to the server at connect (and on every change), so that this page keeps
  // its slot when the server is full; its reply is not an operator's command to show.
  const AUTH_ID = 'auth';
  function authenticate() {
    if (mode === 'replay' || !token || !ws || ws.readyState !== WebSocket.OPEN) return;
    ws.send(JSON.stringify({ id: AUTH_ID, cmd: 'auth', token }));
  }

  function onReply(m) {
    if (m.id === AUTH_ID) return;
    const p = pending.get(m.id);
    pending.delete(m.id);
    if (p && p.button) p.button.classList.remove('busy');
    const cmd = p ? p.cmd : '';
    const ok = m.ok === true;
    const err = m.error || {};
    setAttr(ui.lastReply, 'data-ok', ok ? 'true' : 'false');
    setAttr(ui.lastReply, 'data-code', ok ? '' : str(err.code));
    setAttr(ui.lastReply, 'data-cmd', cmd);
    const who = cmd || `#${str(m.id)}`;
    setText(ui.lastReply, ok ? `${who}: ok${resultSummary(m.result)}`
      : `${who}: ${str(err.code) || 'error'}${err.message ? ' — ' + err.message : ''}`);
    ui.lastReply.title = ui.lastReply.textContent;
    // The replayer answers its commands with the new replay state, bare or under "replay".
    if (ok && m.result && mode === 'replay') {
      const r = m.result.replay || m.result;
      if ('playing' in r || 'speed' in r || 'duration' in r) applyReplayState(r);
    }
  }

  function updateCommandState() {
    const live = mode !== 'replay';
    const can = connected && live && serverCommands && token !== '';
    document.querySelectorAll('#commands button[data-cmd], #drone-rows button[data-cmd], #estop')
      .forEach((b) => { b.disabled = !can; });
    const canReplay = connected && mode === 'replay' && serverCommands;
    for (const c of [$('replay-play'), $('replay-pause'), ui.seek, ui.speed]) c.disabled = !canReplay;
    let hint = '';
    if (live && !token) hint = 'Read-only: no command token. Run `flockctl web-url` on the station and open the address it prints (it ends in `#token=…`), or paste the token in the token field.';
    else if (live && !/^[0-9a-f]{32}$/i.test(token)) hint = 'That is not a token (32 hex digits): the station will answer forbidden.';
    else if (connected && live && !serverCommands) hint = 'This server takes no commands.';
    if (ui.tokenHint.__ft !== hint) {
      // `quoted` parts are shown as code; built as nodes, never as HTML.
      ui.tokenHint.__ft = hint;
      ui.tokenHint.textContent = '';
      if (hint) hint.split('`').forEach((part, i) => ui.tokenHint.appendChild(i % 2 ? el('code', {}, null, part) : document.createTextNode(part)));
    }
    $('estop').title = can ? 'Emergency stop: motors off on every drone, at once'
      : 'E-STOP needs a connection and the command token';
    body.classList.toggle('no-token', live && !token);
  }

  function setToken(v) {
    const changed = str(v).trim() !== token;
    token = str(v).trim();
    if (ui.token.value.trim() !== token) ui.token.value = token;
    updateCommandState();
    if (changed) authenticate();
  }
  // The token leaves the address bar and the history once read (it stays in the page).
  function tokenFromHash() {
    const t = (new URLSearchParams(location.hash.replace(/^#/, '')).get('token') || '').trim();
    if (t && history.replaceState) history.replaceState(null, '', location.pathname + location.search);
    return t;
  }

  document.addEventListener('click', (ev) => {
    const b = ev.target.closest('button[data-cmd]');
    if (!b || b.disabled) return;
    const args = b.dataset.drone ? { drone: b.dataset.drone } : {};
    command(b.dataset.cmd, args, b);
  });
  // 'input' covers typing and pasting; 'change' a scripted clear(). The 500 ms poll below
  // catches whatever fires neither, so the buttons never disagree with the field.
  for (const ev of ['input', 'change']) ui.token.addEventListener(ev, () => setToken(ui.token.value));
  window.addEventListener('hashchange', () => { const h = tokenFromHash(); if (h) setToken(h); });

  // ---------------------------------------------------------------- replay controls
  function replayDuration() {
    const r = flockdView.lastFrame && flockdView.lastFrame.replay;
    if (r && isNum(r.duration)) return r.duration;
    return scene && isNum(scene.duration) ? scene.duration : 0;
  }
  function replayLabel(t) { return `${fmt(t, 2)} / ${fmt(replayDuration(), 2)} s`; }

  function applyReplayState(r) {
    if (!r || typeof r !== 'object') return;
    if ('playing' in r) setAttr(ui.replay, 'data-playing', r.playing ? 'true' : 'false');
    if (isNum(r.duration)) setAttr(ui.seek, 'max', String(r.duration));
    if (isNum(r.speed) && document.activeElement !== ui.speed) {
      // The server may hold a speed the menu lacks (0.1 to 10): show the nearest one.
      const near = SPEEDS.reduce((a, b) => (Math.abs(b - r.speed) < Math.abs(a - r.speed) ? b : a));
      if (ui.speed.value !== String(near)) ui.speed.value = String(near);
    }
  }

  $('replay-play').addEventListener('click', () => command('play'));
  $('replay-pause').addEventListener('click', () => command('pause'));
  // While the operator holds the slider, and briefly after a seek (frames from before it
  // may still be in flight), frames do not move the slider under the pointer.
  ui.seek.addEventListener('pointerdown', () => { seekDragging = true; });
  window.addEventListener('pointerup', () => { if (seekDragging) { seekDragging = false; seekAt = Date.now(); } });
  ui.seek.addEventListener('input', () => { seekAt = Date.now(); setText(ui.replayT, replayLabel(Number(ui.seek.value))); });
  ui.seek.addEventListener('change', () => {
    seekDragging = false;
    seekAt = Date.now();
    command('seek', { t: Number(ui.seek.value) });
  });
  ui.speed.addEventListener('change', () => command('speed', { x: Number(ui.speed.value) }));

  // ---------------------------------------------------------------- connection
  function onHello(m) {
    mode = m.mode === 'replay' ? 'replay' : 'live';
    serverCommands = m.commands !== false;
    if (isNum(m.rate_hz) && m.rate_hz > 0) rateHz = m.rate_hz;
    connected = true;
    backoff = BACKOFF_MIN_MS;
    lastFrameAt = 0;
    refusal = '';
    body.setAttribute('data-mode', mode);
    body.setAttribute('data-connected', 'true');
    body.classList.remove('offline');
    ui.replay.hidden = mode !== 'replay';
    setText(ui.modeBadge, mode === 'replay' ? 'REPLAY' : 'LIVE');
    ui.modeBadge.title = [m.server, m.version].filter(Boolean).join(' ');
    buildScene(m.scene);
    if (mode === 'replay') setText(ui.replayT, replayLabel(0));
    updateCommandState();
    updateConnText();
    authenticate();
  }

  function onMessage(data) {
    const t0 = performance.now();
    let m;
    try { m = JSON.parse(data); } catch (e) { return; }
    if (!m || typeof m !== 'object') return;
    switch (m.type) {
      case 'hello': onHello(m); break;
      case 'frame': {
        onFrame(m);
        // How long the frame took here, from its text to the DOM written (the browser's
        // style, layout and paint come after), for a test or a curious operator to read.
        const ms = flockdView.frameMs;
        ms.push(performance.now() - t0);
        if (ms.length > FRAME_MS_KEEP) ms.shift();
        break;
      }
      case 'event': onEvent(m); break;
      case 'reply': onReply(m); break;
      case 'error':
        // e.g. too_many_clients, sent instead of the hello; the close that follows retries.
        refusal = str(m.error && (m.error.message || m.error.code));
        break;
      default: break;   // later versions add types; the protocol says to ignore them
    }
  }

  function connect() {
    clearTimeout(retryTimer);
    retryTimer = null;
    const scheme = location.protocol === 'https:' ? 'wss' : 'ws';
    let sock;
    try { sock = new WebSocket(`${scheme}://${location.host}/ws`); } catch (e) { onClosed(); return; }
    ws = sock;
    updateConnText();
    // A tunnel that swallows the handshake would leave the page "connecting" forever.
    const guard = setTimeout(() => { if (sock.readyState === WebSocket.CONNECTING) sock.close(); }, CONNECT_TIMEOUT_MS);
    sock.onopen = () => clearTimeout(guard);
    sock.onmessage = (ev) => { if (ws === sock) onMessage(ev.data); };
    sock.onclose = () => { clearTimeout(guard); if (ws === sock) { ws = null; onClosed(); } };
    sock.onerror = () => {};   // a close follows every error; handled there
  }

  function onClosed() {
    connected = false;
    body.setAttribute('data-connected', 'false');
    // The banner waits for a first close: "connecting" at load is not "disconnected".
    body.classList.add('offline');
    for (const p of pending.values()) if (p.button) p.button.classList.remove('busy');
    pending.clear();
    updateCommandState();
    // Exponential backoff with jitter, so that a restarted station is not hit by every
    // open page in the same millisecond.
    const delay = backoff * (0.8 + 0.4 * Math.random());
    backoff = Math.min(backoff * 2, BACKOFF_MAX_MS);
    retryAt = Date.now() + delay;
    retryTimer = setTimeout(connect, delay);
    updateConnText();
  }

  function updateConnText() {
    let text, cls;
    if (connected) {
      const age = Date.now() - lastFrameAt;
      if (lastFrameAt && age > STALE_MS) { text = `connected · no frame for ${Math.round(age / 1000)} s`; cls = 'conn warn'; }
      else if (!lastFrameAt) { text = 'connected · waiting for frames'; cls = 'conn warn'; }
      else { text = 'connected'; cls = 'conn ok'; }
    } else if (body.classList.contains('offline')) {
      // Lost once: say "disconnected" until a hello, also while a new attempt is under way.
      const s = retryTimer ? Math.max(0, Math.ceil((retryAt - Date.now()) / 1000)) : 0;
      text = 'disconnected';
      setText(ui.retry, (refusal ? refusal + ' · ' : '') + (s > 0 ? `reconnecting in ${s} s` : 'reconnecting…'));
      cls = 'conn bad';
    } else {
      text = 'connecting…'; cls = 'conn';
    }
    setText(ui.conn, text);
    setAttr(ui.conn, 'class', cls);
  }

  // ---------------------------------------------------------------- start
  setToken(tokenFromHash());
  buildScene({});
  setInterval(() => {
    updateConnText();
    if (ui.token.value.trim() !== token) setToken(ui.token.value);
  }, 500);
  connect();
})();
