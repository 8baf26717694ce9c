/* quadcosim view: the page's script (cosim/viz/view/app.js). It unpacks plotly.js and the data embedded in
 * the page (cosim/viz/view/page.py) and draws one of four pages: a run (or several overlaid), a sweep, the
 * paper report, the controller benchmark. It makes no request. window.quadcosimView is its handle for tests. */
(async function () {
  'use strict';
  const $ = (id) => document.getElementById(id);
  const view = { ready: false, errors: [], timings: {} };
  const mark = (name) => { view.timings[name] = performance.now(); };
  window.quadcosimView = view;

  function bytesOf(id) {
    const s = $(id).textContent.trim();
    if (Uint8Array.fromBase64) return Uint8Array.fromBase64(s);
    const bin = atob(s);
    const out = new Uint8Array(bin.length);
    for (let i = 0; i < bin.length; i++) out[i] = bin.charCodeAt(i);
    return out;
  }
  async function gunzip(bytes) {
    const ds = new DecompressionStream('gzip');
    const writer = ds.writable.getWriter();
    writer.write(bytes);
    writer.close();
    return new Uint8Array(await new Response(ds.readable).arrayBuffer());
  }
  mark('start');
  const packed = ['qv-lib', 'qv-json', 'qv-bin'].map(bytesOf);
  mark('decoded');
  const [lib, json, bin] = await Promise.all(packed.map(gunzip));
  mark('unpacked');
  const libScript = document.createElement('script');
  libScript.textContent = new TextDecoder().decode(lib);
  document.head.appendChild(libScript);
  const Plotly = window.Plotly;
  const P = JSON.parse(new TextDecoder().decode(json));

  function unshuffle(k) {
    const [off, n] = P.arrays[k];
    const out = new Float64Array(n);
    const u8 = new Uint8Array(out.buffer);
    for (let b = 0; b < 8; b++) {
      const base = off + b * n;
      for (let i = 0; i < n; i++) u8[i * 8 + b] = bin[base + i];
    }
    return out;
  }
  function revive(v) {
    if (v && typeof v === 'object') {
      if (Array.isArray(v)) return v.map(revive);
      if ('$a' in v) return unshuffle(v.$a);
      const o = {};
      for (const k of Object.keys(v)) o[k] = revive(v[k]);
      return o;
    }
    return v;
  }
  mark('library');
  const C = revive(P);
  mark('data');
  view.kind = C.kind;
  view.content = C;

  // ------------------------------------------------------------------ helpers
  const PALETTE = ['#1f77b4', '#d62728', '#2ca02c', '#9467bd', '#ff7f0e', '#17becf', '#8c564b', '#e377c2'];
  const CONFIG = { displaylogo: false, responsive: true, scrollZoom: true, modeBarButtonsToRemove: ['toImage'] };
  // every first drawing of a plot (plotly's promise, resolved after its afterplot): the page is ready when all are
  const drawing = [];
  const newPlot = (...a) => { const p = Plotly.newPlot(...a); drawing.push(p); return p; };
  const react = (...a) => { const p = Plotly.react(...a); drawing.push(p); return p; };
  function el(tag, attrs, ...children) {
    const e = document.createElement(tag);
    for (const [k, v] of Object.entries(attrs || {})) {
      if (k === 'class') e.className = v; else if (k === 'text') e.textContent = v; else e.setAttribute(k, v);
    }
    for (const c of children) if (c != null) e.append(c);
    return e;
  }
  function fmt(v) {
    if (typeof v === 'number') {
      if (!isFinite(v)) return String(v);
      if (Number.isInteger(v)) return String(v);
      const a = Math.abs(v);
      return (a !== 0 && (a < 1e-4 || a >= 1e7)) ? v.toExponential(6).replace(/\.?0+e/, 'e') : String(+v.toPrecision(10));
    }
    if (v === null || v === undefined) return '-';
    return String(v);
  }
  function kvTable(rows, headers) {
    const t = el('table', { class: 'kv' });
    if (headers) t.append(el('thead', {}, el('tr', {}, ...headers.map((h) => el('th', { text: h })))));
    const tb = el('tbody');
    for (const r of rows) tb.append(el('tr', {}, ...r.map((c, i) => el(i ? 'td' : 'th', { text: fmt(c) }))));
    t.append(tb);
    return t;
  }
  function section(title, ...children) {
    return el('section', { class: 'card' }, el('h2', { text: title }), ...children);
  }
  function problems(list) {
    const box = $('qv-problems');
    if (!list || !list.length) return;
    box.hidden = false;
    box.append(el('strong', { text: 'Problems: ' }));
    const ul = el('ul');
    for (const p of list) ul.append(el('li', { text: p }));
    box.append(ul);
  }
  function lowerBound(a, x) { // first index with a[i] >= x
    let lo = 0, hi = a.length;
    while (lo < hi) { const m = (lo + hi) >> 1; if (a[m] < x) lo = m + 1; else hi = m; }
    return lo;
  }
  function nearestIndex(a, x) {
    const i = lowerBound(a, x);
    if (i <= 0) return 0;
    if (i >= a.length) return a.length - 1;
    return (x - a[i - 1] <= a[i] - x) ? i - 1 : i;
  }
  // min/max decimation: the samples of [i0, i1) in `buckets` equal runs; each run keeps its smallest and its
  // largest sample (in time order), so every drawn point is a recorded sample; a non-finite sample is kept
  // (a gap in the line). Few enough samples are all kept.
  function decimate(t, y, i0, i1, buckets) {
    const n = i1 - i0;
    if (n <= 2 * buckets) return { x: t.subarray(i0, i1), y: y.subarray(i0, i1) };
    const xs = new Float64Array(2 * buckets + 2), ys = new Float64Array(2 * buckets + 2);
    let k = 0;
    for (let b = 0; b < buckets; b++) {
      const s = i0 + Math.floor(b * n / buckets), e = i0 + Math.floor((b + 1) * n / buckets);
      let imin = s, imax = s, gap = -1;
      for (let i = s; i < e; i++) {
        const v = y[i];
        if (!(v === v) || v === Infinity || v === -Infinity) { gap = i; continue; }
        if (!(y[imin] <= v)) imin = i;
        if (!(y[imax] >= v)) imax = i;
      }
      if (gap >= 0) { xs[k] = t[gap]; ys[k++] = NaN; }
      const a = Math.min(imin, imax), c = Math.max(imin, imax);
      xs[k] = t[a]; ys[k++] = y[a];
      if (c !== a) { xs[k] = t[c]; ys[k++] = y[c]; }
    }
    return { x: xs.subarray(0, k), y: ys.subarray(0, k) };
  }
  // names and units from the data go into plotly's labels, which read a few HTML tags: shown as text
  const esc = (v) => String(v).replace(/[&<>"]/g, (c) => ({ '&': '&amp;', '<': '&lt;', '>': '&gt;', '"': '&quot;' })[c]);

  // ------------------------------------------------------------------ time plots (runs, kept trajectories)
  // runs: [{label, columns, arrays, units}] -> one figure, one row per signal on one shared time axis; a
  // setpoint column s_des is drawn dashed in the row of s. Zooming or panning re-decimates from the full data.
  function timePlots(div, runs, onHover) {
    const signals = [];
    for (const r of runs) for (const c of r.columns) if (c !== 'time' && !signals.includes(c)) signals.push(c);
    const setpointOf = {}; // setpoint column -> its signal (cosim/viz/view/sources.py: setpoint_columns)
    for (const r of runs) Object.assign(setpointOf, r.setpoints || {});
    const rows = signals.filter((s) => !(s in setpointOf));
    const setpointsOf = (s) => Object.keys(setpointOf).filter((c) => setpointOf[c] === s);
    const n = rows.length, gapFrac = 0.012;
    const layout = {
      height: Math.max(260, 118 * n + 90), margin: { l: 88, r: 16, t: 34, b: 46 }, hovermode: 'x',
      hoversubplots: 'axis', showlegend: runs.length > 1 || signals.length !== rows.length,
      legend: { orientation: 'h', y: 1.0, yanchor: 'bottom', x: 0 }, dragmode: 'zoom',
      xaxis: { anchor: 'y' + (n > 1 ? n : ''), title: { text: 'time [s]' }, showspikes: true, spikemode: 'across',
        spikesnap: 'cursor', spikethickness: 1, spikedash: 'solid', spikecolor: '#777', hoverformat: '.10~g',
        ticklabeloverflow: 'allow' },
    };
    const traces = [], labels = [];
    rows.forEach((s, k) => {
      const ax = 'y' + (k ? k + 1 : '');
      const hi = 1 - k / n, lo = 1 - (k + 1) / n;
      const unit = (runs.find((r) => r.units && r.units[s] !== undefined) || { units: {} }).units[s] || '';
      // the row's name and unit are the page's own labels beside the axis (placeLabels), not plotly axis titles:
      // plotly measures and moves every title against its tick labels, a fifth of the first drawing of 20 rows
      layout['yaxis' + (k ? k + 1 : '')] = { domain: [lo + gapFrac, hi - gapFrac], zeroline: false, hoverformat: '.10~g',
        ticklabeloverflow: 'allow' };
      labels.push(el('div', { class: 'qv-row-label', 'data-axis': 'yaxis' + (k ? k + 1 : '') },
        el('span', { text: s }), unit ? el('span', { text: `[${unit}]` }) : null));
      runs.forEach((r, ri) => {
        for (const [col, sp] of [[s, false], ...setpointsOf(s).map((c) => [c, true])]) {
          if (!r.arrays[col]) continue;
          const color = runs.length > 1 ? PALETTE[ri % PALETTE.length] : (sp ? '#2ca02c' : PALETTE[0]);
          traces.push({ type: 'scatter', mode: 'lines', x: [], y: [], xaxis: 'x', yaxis: ax,
            name: esc(sp ? `${r.label} setpoint` : r.label), legendgroup: (sp ? 'sp:' : 'run:') + ri,
            showlegend: !traces.some((t) => t.legendgroup === (sp ? 'sp:' : 'run:') + ri),
            line: { color, width: sp ? 1.2 : 1.4, dash: sp ? 'dash' : 'solid' },
            hovertemplate: `${esc(col)} = %{y:.10~g}${unit ? ' ' + esc(unit) : ''} at t = %{x:.10~g} s<extra>${esc(r.label)}</extra>`,
            meta: { run: ri, column: col, signal: s, setpoint: sp, unit } });
        }
      });
    });
    let span = null;
    function redecimate(range) {
      const width = Math.max(200, (div._fullLayout && div._fullLayout._size) ? div._fullLayout._size.w : 1000);
      const xs = [], ys = [];
      for (const tr of traces) {
        const r = runs[tr.meta.run], t = r.arrays.time, y = r.arrays[tr.meta.column];
        let i0 = 0, i1 = t.length;
        if (range) {
          const w = range[1] - range[0];
          i0 = Math.max(0, lowerBound(t, range[0] - 0.5 * w) - 1);
          i1 = Math.min(t.length, lowerBound(t, range[1] + 0.5 * w) + 1);
        }
        const d = decimate(t, y, i0, i1, range ? 2 * width : width);
        xs.push(d.x); ys.push(d.y);
      }
      return { xs, ys };
    }
    const first = redecimate(null);
    traces.forEach((tr, i) => { tr.x = first.xs[i]; tr.y = first.ys[i]; });
    const t0 = runs[0].arrays.time;
    // the replay's time: a line over the plot area drawn by the page, not a plotly shape (a shape on an
    // autoranged axis makes every move a full replot of all the rows)
    const cursor = el('div', { class: 'qv-cursor', hidden: '' });
    let cursorT = t0.length ? t0[0] : 0;
    function placeCursor() {
      const L = div._fullLayout;
      if (!L || !L.xaxis || !L.xaxis.l2p) return;
      const px = L.xaxis.l2p(cursorT), inside = px >= 0 && px <= L.xaxis._length;
      cursor.hidden = !inside;
      cursor.dataset.t = String(cursorT);
      if (inside) Object.assign(cursor.style, { left: `${L.xaxis._offset + px}px`, top: `${L._size.t}px`, height: `${L._size.h}px` });
    }
    function placeLabels() {
      const L = div._fullLayout;
      for (const e of labels) {
        const ya = L && L[e.dataset.axis];
        if (ya) Object.assign(e.style, { top: `${ya._offset + 0.5 * ya._length}px`, width: `${Math.max(20, L._size.l - 44)}px` });
      }
    }
    div.classList.add('has-cursor');
    newPlot(div, traces, layout, CONFIG).then(() => { div.append(cursor, ...labels); placeCursor(); placeLabels(); });
    div.on('plotly_afterplot', () => { placeCursor(); placeLabels(); });
    div.on('plotly_relayout', (ev) => {
      let range = null;
      if (ev['xaxis.range[0]'] !== undefined) range = [ev['xaxis.range[0]'], ev['xaxis.range[1]']];
      else if (ev['xaxis.range']) range = ev['xaxis.range'];
      else if (!ev['xaxis.autorange']) return;
      span = range;
      const d = redecimate(range);
      Plotly.restyle(div, { x: d.xs, y: d.ys }, traces.map((_, i) => i));
    });
    if (onHover) div.on('plotly_hover', (ev) => { if (ev.points && ev.points.length) onHover(ev.points[0].x); });
    return {
      setCursor(t) { cursorT = t; placeCursor(); },
      cursor: () => cursorT,
      range: () => span,
    };
  }

  // ------------------------------------------------------------------ flight replay
  function rotate(outline, x, y, phi) {
    const c = Math.cos(phi), s = Math.sin(phi), px = [], py = [];
    for (const seg of outline) {
      for (const [bx, by] of seg) { px.push(x + c * bx - s * by); py.push(y + s * bx + c * by); }
      px.push(null); py.push(null);
    }
    return [px, py];
  }
  function replay(container, runs, controlsBox) {
    const flights = runs.map((r, i) => ({ r, i })).filter((f) => f.r.vehicle);
    if (!flights.length) return null;
    const div = el('div', { id: 'qv-replay', class: 'plot' });
    container.append(div);
    let xmin = Infinity, xmax = -Infinity, ymin = Infinity, ymax = -Infinity, span = 0;
    for (const { r } of flights) {
      const v = r.vehicle;
      for (const [k, lo] of [['x', true], ['y', false], ['x_des', true], ['y_des', false]]) {
        const a = v[k] && r.arrays[v[k]];
        if (!a) continue;
        for (const q of a) if (isFinite(q)) {
          if (lo) { xmin = Math.min(xmin, q); xmax = Math.max(xmax, q); } else { ymin = Math.min(ymin, q); ymax = Math.max(ymax, q); }
        }
      }
      span = Math.max(span, r.span);
    }
    if (!isFinite(xmin)) { xmin = -1; xmax = 1; ymin = -1; ymax = 1; }
    const m = 2.5 * span, half = 0.5 * Math.max(xmax - xmin + 2 * m, ymax - ymin + 2 * m);
    const cx = 0.5 * (xmin + xmax), cy = 0.5 * (ymin + ymax);
    const traces = [], vehicleIdx = [];
    flights.forEach(({ r, i }) => {
      const v = r.vehicle, t = r.arrays.time;
      const tx = [], ty = []; // the trail: every k-th sample, at most 4000
      const step = Math.max(1, Math.ceil(t.length / 4000));
      for (let k = 0; k < t.length; k += step) { tx.push(r.arrays[v.x][k]); ty.push(r.arrays[v.y][k]); }
      const tint = flights.length > 1 ? PALETTE[i % PALETTE.length] : C.colors.trail;
      traces.push({ type: 'scatter', mode: 'lines', x: tx, y: ty, name: `${r.label} trail`, line: { color: tint, width: 1 },
        hoverinfo: 'skip', legendgroup: 'r' + i });
      const body = flights.length > 1 ? PALETTE[i % PALETTE.length] : C.colors.body;
      const base = traces.length;
      traces.push({ type: 'scatter', mode: 'lines', x: [], y: [], name: r.label, line: { color: body, width: 4 }, hoverinfo: 'skip', legendgroup: 'r' + i, meta: { role: 'body', run: i } });
      traces.push({ type: 'scatter', mode: 'lines', x: [], y: [], showlegend: false, line: { color: C.colors.rotor, width: 4 }, hoverinfo: 'skip', meta: { role: 'rotors', run: i } });
      traces.push({ type: 'scatter', mode: 'markers', x: [0], y: [0], showlegend: false, marker: { color: body, size: 7 },
        hovertemplate: `${esc(r.label)}<br>x = %{x:.10~g} m<br>y = %{y:.10~g} m<extra></extra>`, meta: { role: 'centre', run: i } });
      traces.push({ type: 'scatter', mode: 'lines', x: [], y: [], showlegend: false, line: { color: C.colors.thrust, width: 2 }, hoverinfo: 'skip', meta: { role: 'thrust', run: i } });
      traces.push({ type: 'scatter', mode: 'markers', x: [], y: [], name: 'setpoint', showlegend: i === flights[0].i,
        marker: { symbol: 'x-thin', size: 12, line: { width: 2, color: C.colors.goal } }, hovertemplate: 'setpoint (%{x:.4g}, %{y:.4g}) m<extra></extra>', meta: { role: 'setpoint', run: i } });
      vehicleIdx.push({ r, base });
    });
    const layout = { height: 460, margin: { l: 50, r: 10, t: 10, b: 40 }, showlegend: true,
      legend: { orientation: 'h', y: -0.2, yanchor: 'top' }, hovermode: 'closest',
      xaxis: { range: [cx - half, cx + half], title: { text: 'x [m]' }, zeroline: false },
      yaxis: { range: [cy - half, cy + half], title: { text: 'y [m]' }, scaleanchor: 'x', scaleratio: 1, zeroline: false } };
    const t0 = flights[0].r.arrays.time;
    const scrub = el('input', { type: 'range', id: 'qv-scrub', min: '0', max: String(Math.max(0, t0.length - 1)), step: '1', value: '0', 'aria-label': 'time' });
    const play = el('button', { id: 'qv-play', type: 'button', text: 'Play' });
    const speed = el('select', { id: 'qv-speed', 'aria-label': 'speed' });
    for (const s of [0.1, 0.25, 0.5, 1, 2, 5, 10]) speed.append(el('option', { value: String(s), text: `${s}x`, ...(s === 1 ? { selected: '' } : {}) }));
    const label = el('span', { id: 'qv-time-label', class: 'mono' });
    controlsBox.append(el('div', { class: 'controls' }, play, scrub, speed, label));
    const state = { t: t0.length ? t0[0] : 0, playing: false, cursor: null, states: [] };

    function vehicles(t) { // the traces' x, y of the vehicles at time t (nearest recorded sample)
      const xs = [], ys = [], idx = [];
      state.states = [];
      for (const { r, base } of vehicleIdx) {
        const v = r.vehicle, k = nearestIndex(r.arrays.time, t);
        const x = r.arrays[v.x][k], y = r.arrays[v.y][k], phi = r.arrays[v.phi][k];
        const body = rotate([r.outline[0], r.outline[1], r.outline[3]], x, y, phi);
        const rotors = rotate([r.outline[2], r.outline[4]], x, y, phi);
        xs.push(body[0], rotors[0], [x]); ys.push(body[1], rotors[1], [y]); idx.push(base, base + 1, base + 2);
        const arrows = [];
        if (r.thrusts) { // as drawing.py's _draw_arrow: from the rotor's top along the body's up axis, with a head
          for (const [mast, f] of [[r.outline[1], r.thrusts[0][k]], [r.outline[3], r.thrusts[1][k]]]) {
            const [hx, top] = mast[1], a = f * r.arrow_per_newton;
            if (!(a > 0)) continue;
            const head = C.arrow.head * Math.min(a, r.arrow_full), w = C.arrow.head_half_width * head;
            arrows.push([[hx, top], [hx, top + a]], [[hx - w, top + a - head], [hx, top + a], [hx + w, top + a - head]]);
          }
        }
        const th = rotate(arrows, x, y, phi);
        xs.push(th[0]); ys.push(th[1]); idx.push(base + 3);
        const gx = v.x_des ? r.arrays[v.x_des][k] : null, gy = v.y_des ? r.arrays[v.y_des][k] : null;
        xs.push(gx === null ? [] : [gx]); ys.push(gy === null ? [] : [gy]); idx.push(base + 4);
        state.states.push({ label: r.label, index: k, t: r.arrays.time[k], x, y, phi });
      }
      return { xs, ys, idx };
    }
    function draw(t) {
      const v = vehicles(t);
      Plotly.restyle(div, { x: v.xs, y: v.ys }, v.idx);
    }
    function showTime(t) {
      state.t = t;
      scrub.value = String(nearestIndex(t0, t));
      label.textContent = `t = ${(+t).toFixed(3)} s`;
    }
    function setTime(t, from) {
      const k = from === 'scrub' ? scrub.value : null;
      showTime(t);
      if (k !== null) scrub.value = k;
      draw(t);
      if (state.cursor) state.cursor(t);
    }
    scrub.addEventListener('input', () => { stop(); setTime(t0[+scrub.value], 'scrub'); });
    let last = null;
    function frame(now) {
      if (!state.playing) return;
      if (last !== null) {
        let t = state.t + (now - last) / 1000 * +speed.value;
        if (t >= t0[t0.length - 1]) { t = t0[t0.length - 1]; setTime(t); stop(); return; }
        setTime(t);
      }
      last = now;
      requestAnimationFrame(frame);
    }
    function stop() { state.playing = false; play.textContent = 'Play'; last = null; }
    play.addEventListener('click', () => {
      if (state.playing) { stop(); return; }
      if (state.t >= t0[t0.length - 1]) setTime(t0[0]);
      state.playing = true; play.textContent = 'Pause'; last = null; requestAnimationFrame(frame);
    });
    // the first drawing has the vehicles at the first sample already (no restyle before the page is ready)
    const first = vehicles(state.t);
    first.idx.forEach((j, n) => { traces[j].x = first.xs[n]; traces[j].y = first.ys[n]; });
    showTime(state.t);
    newPlot(div, traces, layout, CONFIG);
    return { setTime, state, stop, div };
  }

  // ------------------------------------------------------------------ pages
  function runPage(main, runs) {
    const problemsList = [];
    for (const r of runs) for (const p of r.problems) problemsList.push(runs.length > 1 ? `${r.label}: ${p}` : p);
    problems(problemsList);
    const left = el('div', { class: 'col-main' }), side = el('div', { class: 'col-side' });
    main.append(el('div', { class: 'grid' }, left, side));
    const timeDiv = el('div', { id: 'qv-time', class: 'plot' });
    const replayCard = section('Flight replay');
    const controls = el('div');
    side.append(replayCard);
    let rp = null;
    left.append(section('Signals', el('p', { class: 'hint', text: 'Drag to zoom (double-click: whole run), hover for the recorded values; the red line is the replay time.' }), timeDiv));
    const tp = timePlots(timeDiv, runs, (t) => { if (rp && !rp.state.playing) rp.setTime(t, 'hover'); });
    rp = replay(replayCard, runs, controls);
    if (rp) { replayCard.append(controls); rp.state.cursor = tp.setCursor; } else {
      replayCard.append(el('p', { class: 'hint', text: 'No planar quadrotor state (x, y, phi) in this result: no replay.' }));
    }
    const mkeys = [], mmap = runs.map((r) => new Map(r.metrics));
    for (const r of runs) for (const [k] of r.metrics) if (!mkeys.includes(k)) mkeys.push(k);
    side.append(section('Metrics', kvTable(mkeys.map((k) => [k, ...mmap.map((m) => m.get(k))]), runs.length > 1 ? ['metric', ...runs.map((r) => r.label)] : null)));
    for (const r of runs) {
      const det = el('details', { open: '' }, el('summary', { text: `Metadata: ${r.label}` }), kvTable(r.metadata),
        el('details', {}, el('summary', { text: 'Scenario (resolved)' }), el('pre', { text: JSON.stringify(r.scenario, null, 2) })));
      side.append(el('section', { class: 'card' }, det));
    }
    view.time = timeDiv; view.replay = rp;
    view.setTime = (t) => rp && rp.setTime(t);
    view.vehicles = () => (rp ? rp.state.states : []);
  }

  function sweepPage(main) {
    problems(C.problems);
    const cols = C.columns, n = C.status.length, fields = C.fields;
    const ok = [], bad = [];
    for (let i = 0; i < n; i++) (C.status[i] === 'ok' ? ok : bad).push(i);
    const metricSel = el('select', { id: 'qv-metric', 'aria-label': 'metric' });
    const metrics = C.metrics.filter((m) => cols[m]);
    for (const m of metrics) metricSel.append(el('option', { value: m, text: m }));
    const hasValues = (m) => ok.some((i) => isFinite(cols[m][i]));
    const pref = ['success', 'recovery_time'].find((m) => metrics.includes(m) && hasValues(m)) || metrics.find(hasValues);
    if (pref) metricSel.value = pref;
    const xSel = el('select', { id: 'qv-xfield', 'aria-label': 'x field' }), ySel = el('select', { id: 'qv-yfield', 'aria-label': 'y field' });
    for (const f of fields) { xSel.append(el('option', { value: f, text: f })); ySel.append(el('option', { value: f, text: f })); }
    if (fields.length > 1) ySel.value = fields[1];
    const plotDiv = el('div', { id: 'qv-sweep', class: 'plot' });
    const pointBox = el('div', { id: 'qv-point' }, el('p', { class: 'hint', text: 'Click a point to see its values.' }));
    const head = el('div', {}, el('p', { text: C.description || '' }),
      el('p', { class: 'hint', text: `${n} points, ${ok.length} ok, ${bad.length} failed; fields: ${fields.join(', ')}` +
        (C.trajectories_kept ? `; ${C.trajectories_kept} trajectories kept (${Object.keys(C.trajectories).length} embedded)` : '') }));
    const ctl = el('div', { class: 'controls' }, el('label', { text: 'metric ' }, metricSel),
      fields.length > 1 ? el('label', { text: ' x ' }, xSel) : null, fields.length > 1 ? el('label', { text: ' y ' }, ySel) : null);
    const left = el('div', { class: 'col-main' }), side = el('div', { class: 'col-side' });
    main.append(el('div', { class: 'grid' }, left, side));
    left.append(section(`Sweep ${C.label}`, head, ctl, plotDiv));
    side.append(section('Point', pointBox));
    let plotted = { map: null, mode: null };

    function gridOf(fx, fy) {
      if (fields.length !== 2) return null;
      const xs = [...new Set(Array.from(cols[fx]))].sort((a, b) => a - b), ys = [...new Set(Array.from(cols[fy]))].sort((a, b) => a - b);
      if (xs.length * ys.length !== n || fields.length !== 2) return null;
      const key = new Map();
      for (let i = 0; i < n; i++) { const k = cols[fx][i] + '|' + cols[fy][i]; if (key.has(k)) return null; key.set(k, i); }
      return { xs, ys, key };
    }
    // A WebGL scatter coloured point by point makes plotly format and parse one colour string per point (10 s
    // for 10^5 points on this machine): above SCATTERGL_ABOVE points the colours are COLOUR_CLASSES equal
    // classes of the metric's range instead, one trace each with one colour (the class centre's on the same
    // colour scale), and a colour bar of the whole range; hover and click still give every point's own values.
    const COLOUR_CLASSES = 32;
    const VIRIDIS = ['#440154', '#48186a', '#472d7b', '#424086', '#3b528b', '#33638d', '#2c728e', '#26828e', '#21918c',
      '#1fa088', '#28ae80', '#3fbc73', '#5ec962', '#84d44b', '#addc30', '#d8e219', '#fde725'];
    function scaleColour(stops, f) { // stops: equally spaced '#rrggbb'; f in [0, 1]
      const x = Math.min(Math.max(f, 0), 1) * (stops.length - 1), i = Math.min(stops.length - 2, Math.floor(x)), w = x - i;
      const c = (s, k) => parseInt(s.slice(1 + 2 * k, 3 + 2 * k), 16);
      return `rgb(${[0, 1, 2].map((k) => Math.round(c(stops[i], k) * (1 - w) + c(stops[i + 1], k) * w)).join(',')})`;
    }
    function colourClasses(tr, values, isBool) {
      let lo = Infinity, hi = -Infinity;
      for (const v of values) if (isFinite(v)) { if (v < lo) lo = v; if (v > hi) hi = v; }
      const stops = isBool ? ['#f4a582', '#4393c3'] : VIRIDIS, k = isBool ? 2 : COLOUR_CLASSES;
      const members = Array.from({ length: k + 1 }, () => []); // the last: no finite value
      const width = hi > lo ? (hi - lo) / k : 1;
      values.forEach((v, j) => members[isFinite(v) ? Math.min(k - 1, Math.floor((v - lo) / width)) : k].push(j));
      const out = [];
      members.forEach((js, b) => {
        if (!js.length) return;
        const pick = (a) => Float64Array.from(js, (j) => a[j]);
        out.push({ ...tr, x: pick(tr.x), y: pick(tr.y), customdata: js.map((j) => tr.customdata[j]), legendgroup: 'ok',
          showlegend: !out.length, marker: { size: tr.marker.size, color: b < k ? scaleColour(stops, (b + 0.5) / k) : '#999' },
          meta: { colourClass: b < k ? [lo + b * width, lo + (b + 1) * width] : null } });
      });
      const scale = stops.map((c, i) => [i / (stops.length - 1), c]);
      out.push({ type: 'scatter', mode: 'markers', x: [null], y: [null], showlegend: false, hoverinfo: 'skip',
        marker: { color: [lo, hi], cmin: lo, cmax: isFinite(hi) && hi > lo ? hi : lo + 1, colorscale: scale, showscale: true,
          colorbar: tr.marker.colorbar } });
      return out;
    }
    function draw() {
      const m = metricSel.value, fx = fields.length > 1 ? xSel.value : fields[0], fy = fields.length > 1 ? ySel.value : null;
      const mv = m ? cols[m] : null, isBool = C.bools.includes(m);
      const traces = [], layout = { height: 560, margin: { l: 70, r: 20, t: 20, b: 60 }, hovermode: 'closest',
        xaxis: { title: { text: esc(fx) } }, yaxis: { title: { text: esc(fy || m || '') } }, legend: { orientation: 'h', y: -0.15 } };
      const grid = fy && fy !== fx ? gridOf(fx, fy) : null;
      const failedTrace = (ys) => ({ type: n > 5000 ? 'scattergl' : 'scatter', mode: 'markers', name: `failed (${bad.length})`,
        x: bad.map((i) => cols[fx][i]), y: ys, customdata: bad,
        marker: { symbol: 'x', color: '#d62728', size: 9, line: { width: 1 } }, hovertemplate: 'failed point %{customdata}<extra></extra>' });
      if (grid) {
        const z = grid.ys.map(() => grid.xs.map(() => null)), ids = grid.ys.map(() => grid.xs.map(() => -1));
        const xi = new Map(grid.xs.map((v, i) => [v, i])), yi = new Map(grid.ys.map((v, i) => [v, i]));
        for (let i = 0; i < n; i++) {
          const a = yi.get(cols[fy][i]), b = xi.get(cols[fx][i]);
          ids[a][b] = i;
          if (mv && C.status[i] === 'ok' && isFinite(mv[i])) z[a][b] = mv[i];
        }
        traces.push({ type: 'heatmap', name: m, x: grid.xs, y: grid.ys, z, customdata: ids, colorscale: isBool ? [[0, '#f4a582'], [1, '#4393c3']] : 'Viridis',
          colorbar: { title: { text: esc(m) } }, hovertemplate: `${esc(fx)} = %{x}<br>${esc(fy)} = %{y}<br>${esc(m)} = %{z}<br>point %{customdata}<extra></extra>`, hoverongaps: true });
        traces.push(failedTrace(bad.map((i) => cols[fy][i])));
        plotted = { mode: 'grid' };
      } else {
        const type = n > 5000 ? 'scattergl' : 'scatter';
        const yv = fy && fy !== fx ? cols[fy] : mv;
        const okx = new Float64Array(ok.length), oky = new Float64Array(ok.length), okc = new Float64Array(ok.length);
        ok.forEach((i, k) => { okx[k] = cols[fx][i]; oky[k] = yv ? yv[i] : 0; okc[k] = mv ? mv[i] : 0; });
        const tr = { type, mode: 'markers', name: `ok (${ok.length})`, x: okx, y: oky, customdata: ok,
          marker: { size: n > 20000 ? 3 : 7, color: okc, colorscale: isBool ? [[0, '#f4a582'], [1, '#4393c3']] : 'Viridis', showscale: !!(fy && fy !== fx && m), colorbar: { title: { text: esc(m) } } },
          hovertemplate: `${esc(fx)} = %{x}<br>${esc(fy && fy !== fx ? fy : m)} = %{y}<br>point %{customdata}<extra></extra>` };
        if (!(fy && fy !== fx)) { tr.marker.color = PALETTE[0]; tr.marker.showscale = false; }
        if (type === 'scattergl' && tr.marker.showscale) traces.push(...colourClasses(tr, okc, isBool));
        else traces.push(tr);
        let fyv;
        if (fy && fy !== fx) fyv = bad.map((i) => cols[fy][i]);
        else { let lo = Infinity; for (const v of oky) if (isFinite(v) && v < lo) lo = v; fyv = bad.map(() => (isFinite(lo) ? lo : 0)); }
        traces.push(failedTrace(fyv));
        plotted = { mode: 'scatter' };
      }
      react(plotDiv, traces, layout, CONFIG);
    }
    function rerunSnippet(i) {
      const changes = {};
      for (const f of fields) changes[f] = cols[f][i];
      const src = C.source || 'SWEEP.yaml';
      return ['python - <<\'EOF\'', 'import quadcosim', 'from pathlib import Path', 'from cosim.cli import save_run',
        'from cosim.studies import load_sweep', `sweep = load_sweep(${JSON.stringify(src)})`,
        'sc = quadcosim.load_scenario(sweep.base, base_dir=Path(sweep.base_source).parent)',
        `sc = sc.with_changes(${JSON.stringify(changes)})`, 'r = quadcosim.run_scenario(sc)',
        `save_run(r, quadcosim.compute_metrics(r, sc), "runs/sweep-point-${C.hashes[i]}")`, 'EOF',
        `quadcosim view runs/sweep-point-${C.hashes[i]}`].join('\n');
    }
    function showPoint(i) {
      pointBox.textContent = '';
      const rows = [['point', C.point_id ? C.point_id[i] : i], ['hash', C.hashes[i]], ['status', C.status[i]]];
      const f = C.failed.find((q) => q.index === i);
      if (f) rows.push(['error_type', f.error_type], ['error', f.error]);
      for (const k of fields) rows.push([k, cols[k][i]]);
      for (const k of C.metrics) if (cols[k]) rows.push([k, C.bools.includes(k) ? (isNaN(cols[k][i]) ? '-' : String(cols[k][i] === 1)) : cols[k][i]]);
      pointBox.append(kvTable(rows));
      const tr = C.trajectories[C.hashes[i]];
      if (tr) {
        const d = el('div', { id: 'qv-point-traj', class: 'plot' });
        pointBox.append(el('h3', { text: 'Trajectory (kept by the sweep)' }), d);
        timePlots(d, [{ label: `point ${i}`, columns: tr.columns, arrays: tr.arrays, units: {} }]);
      } else {
        pointBox.append(el('h3', { text: 'Rerun this point' }), el('pre', { id: 'qv-rerun', text: rerunSnippet(i) }),
          el('p', { class: 'hint', text: C.trajectories_kept ? 'Its trajectory is not embedded in this page.' : 'The sweep kept no trajectories (quadcosim sweep --keep-trajectories keeps them).' }));
      }
      view.selected = i;
    }
    for (const s of [metricSel, xSel, ySel]) s.addEventListener('change', draw);
    draw();
    plotDiv.on('plotly_click', (ev) => {
      const p = ev.points && ev.points[0];
      if (!p) return;
      const i = Array.isArray(p.customdata) ? p.customdata[0] : p.customdata;
      if (typeof i === 'number' && i >= 0) showPoint(i);
    });
    if (bad.length) {
      const t = el('table', { id: 'qv-failed', class: 'kv' }, el('thead', {}, el('tr', {}, ...['point', ...fields, 'error_type', 'error'].map((h) => el('th', { text: h })))));
      const tb = el('tbody');
      for (const q of C.failed.slice(0, 1000)) {
        const row = el('tr', { class: 'clickable' }, el('td', { text: String(C.point_id ? C.point_id[q.index] : q.index) }), ...fields.map((f) => el('td', { text: fmt(cols[f][q.index]) })),
          el('td', { text: q.error_type }), el('td', { text: q.error }));
        row.addEventListener('click', () => showPoint(q.index));
        tb.append(row);
      }
      t.append(tb);
      left.append(section(`Failed points (${bad.length}${bad.length > 1000 ? ', the first 1000 listed' : ''})`, t));
    }
    side.append(el('section', { class: 'card' }, el('details', {}, el('summary', { text: 'Sweep metadata' }), kvTable(C.metadata))));
    view.sweep = plotDiv; view.showPoint = showPoint; view.plotted = () => plotted;
  }

  function markdownCard(title) {
    const d = el('div', { class: 'markdown' });
    d.innerHTML = C.markdown_html; // produced by cosim/viz/view/markdown.py: every text is escaped there
    return el('section', { class: 'card' }, el('details', {}, el('summary', { text: title }), d));
  }

  function reportPage(main) {
    const vals = C.values, names = Object.keys(vals);
    const num = (v) => typeof v === 'number' && isFinite(v);
    const compared = names.filter((k) => num(vals[k].paper) && (num(vals[k].paper_mode) || num(vals[k].accurate)));
    const rel = (v, p) => (p !== 0 ? 100 * (v - p) / Math.abs(p) : (v === 0 ? 0 : NaN));
    const traces = [['paper_mode', 'paper mode (the published conventions)', '#1f77b4'], ['accurate', 'accurate (RK4, g = 9.8)', '#ff7f0e']].map(([key, label, color]) => {
      const ks = compared.filter((k) => num(vals[k][key]));
      return { type: 'scatter', mode: 'markers', name: label, y: ks, x: ks.map((k) => rel(vals[k][key], vals[k].paper)),
        customdata: ks.map((k) => [vals[k].paper, vals[k][key], vals[k].unit || '']), marker: { color, size: 9 },
        hovertemplate: `%{y}<br>paper %{customdata[0]:.6~g} %{customdata[2]}<br>${key.replace('_', ' ')} %{customdata[1]:.6~g}<br>difference %{x:.3~g} %<extra></extra>` };
    });
    const div = el('div', { id: 'qv-report-plot', class: 'plot' });
    main.append(section('The paper\'s numbers beside the reproduced ones', el('p', { class: 'hint', text: 'Difference from the published value, in % of it (hover for the values).' }), div));
    newPlot(div, traces, { height: Math.max(300, 22 * compared.length + 120), margin: { l: 260, r: 20, t: 10, b: 50 },
      xaxis: { title: { text: 'reproduced - paper [% of paper]' }, zeroline: true }, yaxis: { automargin: true, type: 'category' },
      legend: { orientation: 'h', y: 1.02, yanchor: 'bottom' }, hovermode: 'closest' }, CONFIG);
    const extra = [];
    for (const k of names) for (const f of Object.keys(vals[k])) if (!['paper', 'paper_mode', 'accurate', 'unit', 'note'].includes(f) && !extra.includes(f)) extra.push(f);
    const filter = el('input', { id: 'qv-filter', type: 'search', placeholder: 'filter quantities' });
    const headers = ['quantity', 'unit', 'paper', 'paper mode', 'accurate', ...extra, 'note'];
    const t = el('table', { id: 'qv-values', class: 'kv' }, el('thead', {}, el('tr', {}, ...headers.map((h) => el('th', { text: h })))));
    const tb = el('tbody');
    for (const k of names) {
      const v = vals[k];
      tb.append(el('tr', { 'data-name': k }, el('th', { text: k }), ...['unit', 'paper', 'paper_mode', 'accurate', ...extra, 'note'].map((f) => el('td', { text: fmt(v[f]) }))));
    }
    t.append(tb);
    filter.addEventListener('input', () => { for (const r of tb.rows) r.hidden = !r.dataset.name.includes(filter.value); });
    main.append(section('values.json', filter, el('div', { class: 'scroll' }, t)));
    main.append(section('Report metadata', kvTable(C.metadata)));
    main.append(markdownCard('REPORT.md (with its figures)'));
    view.report = div;
  }

  function benchmarkPage(main) {
    const R = C.results, ctrls = Object.keys(R.controllers || {});
    const color = (c) => PALETTE[ctrls.indexOf(c) % PALETTE.length];
    const figs = [];
    function smallMultiples(id, title, table) { // table: {controller: {metric: number}}
      const metrics = [];
      for (const c of ctrls) for (const [k, v] of Object.entries(table[c] || {})) if (typeof v === 'number' && !metrics.includes(k)) metrics.push(k);
      if (!metrics.length) return;
      const cols = Math.min(4, metrics.length), rows = Math.ceil(metrics.length / cols);
      const layout = { height: 210 * rows + 60, margin: { l: 50, r: 10, t: 30, b: 30 }, showlegend: false, grid: { rows, columns: cols, pattern: 'independent' }, annotations: [] };
      const traces = metrics.map((mk, i) => {
        const ax = i ? i + 1 : '';
        layout['yaxis' + ax] = { automargin: true };
        layout['xaxis' + ax] = { type: 'category' };
        layout.annotations.push({ text: esc(mk), xref: `x${ax} domain`, yref: `y${ax} domain`, x: 0.5, y: 1.12, showarrow: false, font: { size: 11 } });
        return { type: 'bar', x: ctrls, y: ctrls.map((c) => (table[c] || {})[mk]), xaxis: 'x' + ax, yaxis: 'y' + ax, name: mk,
          marker: { color: ctrls.map(color) }, hovertemplate: `%{x}: ${esc(mk)} = %{y:.6~g}<extra></extra>` };
      });
      const d = el('div', { id, class: 'plot' });
      main.append(section(title, d));
      newPlot(d, traces, layout, CONFIG);
      figs.push(d);
    }
    for (const [task, table] of Object.entries(R)) {
      if (['controllers', 'episodes', 'per_episode', 'random'].includes(task) || typeof table !== 'object' || !table) continue;
      smallMultiples(`qv-task-${task}`, `Task ${task}`, table);
    }
    for (const [set, table] of Object.entries(R.random || {})) smallMultiples(`qv-random-${set}`, `Random goals, ${set} (${R.episodes || ''} episodes)`, table);
    const pe = R.per_episode || {};
    const sets = Object.keys(pe);
    if (sets.length) {
      const keys = [];
      for (const s of sets) for (const c of ctrls) for (const e of pe[s][c] || []) for (const [k, v] of Object.entries(e)) if (typeof v === 'number' && !keys.includes(k)) keys.push(k);
      const sel = el('select', { id: 'qv-episode-metric' });
      for (const k of keys) sel.append(el('option', { value: k, text: k }));
      if (keys.includes('final_error')) sel.value = 'final_error';
      const d = el('div', { id: 'qv-episodes', class: 'plot' });
      main.append(section('Per episode', el('label', { text: 'metric ' }, sel), d));
      const draw = () => {
        const k = sel.value;
        const traces = ctrls.map((c) => {
          const xs = [], ys = [];
          for (const s of sets) for (const e of pe[s][c] || []) if (typeof e[k] === 'number') { xs.push(s); ys.push(e[k]); }
          return { type: 'box', name: c, x: xs, y: ys, marker: { color: color(c) }, boxpoints: 'outliers', hovertemplate: `${esc(c)} %{x}: %{y:.6~g}<extra></extra>` };
        });
        react(d, traces, { height: 460, boxmode: 'group', margin: { l: 60, r: 10, t: 10, b: 40 }, yaxis: { title: { text: esc(k) }, type: k.includes('error') ? 'log' : 'linear' }, legend: { orientation: 'h', y: 1.05 } }, CONFIG);
      };
      sel.addEventListener('change', draw);
      draw();
      figs.push(d);
    }
    main.append(markdownCard('README.md (the benchmark\'s tables and figures)'));
    view.figures = figs;
  }

  // ------------------------------------------------------------------ start
  window.addEventListener('error', (e) => view.errors.push(String(e.message)));
  const main = $('qv-main');
  main.textContent = '';
  try {
    if (C.kind === 'run') runPage(main, C.runs);
    else if (C.kind === 'sweep') sweepPage(main);
    else if (C.kind === 'report') reportPage(main);
    else if (C.kind === 'benchmark') benchmarkPage(main);
    mark('plotted');
    await Promise.all(drawing);
    mark('drawn');
    view.ready = true;
    document.body.dataset.ready = 'true';
  } catch (e) {
    problems([`the page could not be drawn: ${e}`]);
    throw e;
  }
})();
