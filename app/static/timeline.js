/* NeME annotation timeline: lanes drawn with plotly.js, tracks and overlays in the DOM.
 *
 * Example (what app/timeline.py's js_on_load does once plotly.js and this file are loaded):
 *   NemeTimeline.mount(element, props, watch, cfg);
 *
 * Reads the props overview / view / segments / cursor (see app/timeline.py) and writes each
 * interaction as an event object into props.value (one per task, so each fires "change").
 * Times are seconds from the recording's first frame.
 */
(function () {
  "use strict";

  var MARGIN = { l: 64, r: 14, t: 6, b: 26 };
  var TITLE_H = 14;  // px: the strip of a lane's title, above its data
  var MIN_GROUP = 40;  // px: the least height of a joint lane
  var HEIGHT = { group: 84, probabilities: 64, suggestions: 34, events: 46, segments: 40 };
  var GAP = 6;
  var EDGE_PX = 6;          // grab distance of a segment edge
  var CLICK_PX = 3;         // a drag shorter than this is a click
  var CURSOR_MS = 50;       // cursor events at most 20 per second
  var FAST_MS = 30;         // while dragging the cursor: direct updates at most 33 per second
  var VIEW_MS = 180;        // a view event once the view has settled
  var PROVISIONAL_MS = 4000;
  var PALETTE = ["#4e79a7", "#f28e2b", "#e15759", "#76b7b2", "#59a14f", "#edc948", "#b07aa1",
                 "#ff9da7", "#9c755f", "#bab0ac"];

  function clamp(v, lo, hi) { return Math.max(lo, Math.min(hi, v)); }
  function el(tag, cls, parent) {
    var n = document.createElement(tag);
    if (cls) n.className = cls;
    if (parent) parent.appendChild(n);
    return n;
  }
  // seconds from the start, as the selected segment's fields show them (the hint's unit)
  function secs(t) {
    if (t === null || t === undefined || !isFinite(t)) return "-";
    return (Math.round(t * 1000) / 1000).toString() + " s";
  }

  function fmt(t) {
    if (t === null || t === undefined || !isFinite(t)) return "-";
    var s = Math.abs(t), sign = t < 0 ? "-" : "";
    if (s < 60) return sign + s.toFixed(s < 10 ? 2 : 1) + " s";
    var h = Math.floor(s / 3600), m = Math.floor((s % 3600) / 60), r = s % 60;
    var rs = (r < 10 ? "0" : "") + r.toFixed(1);
    return sign + (h ? h + ":" + (m < 10 ? "0" : "") + m : m) + ":" + rs;
  }
  function esc(s) {
    return String(s === null || s === undefined ? "" : s).replace(/[&<>"']/g, function (c) {
      return { "&": "&amp;", "<": "&lt;", ">": "&gt;", '"': "&quot;", "'": "&#39;" }[c];
    });
  }
  function typing(target) {
    if (!target || !target.tagName) return false;
    if (target.isContentEditable) return true;
    var tag = target.tagName;
    if (tag === "TEXTAREA" || tag === "SELECT") return true;
    if (tag !== "INPUT") return false;
    var type = (target.type || "text").toLowerCase();
    return ["checkbox", "radio", "button", "submit", "reset", "color", "file"].indexOf(type) < 0;
  }

  function mount(element, props, watch, cfg) {
    var W = window.__nemeTimeline;
    var keep = W.state[cfg.elem_id] = W.state[cfg.elem_id] || { seq: 0, props: {}, hidden: null };
    var names = ["overview", "view", "segments", "cursor"];
    // props arrive as JSON text (cheap for Gradio to copy); parse each once
    function decode(v) {
      if (typeof v !== "string") return v === undefined ? null : v;
      try { return JSON.parse(v); } catch (e) { console.error("timeline: bad prop", e); return null; }
    }
    names.forEach(function (k) {
      var v = decode(props[k]);
      if (v !== null) keep.props[k] = v;
    });
    var colours = {}, labels = {}, hotkeys = {};
    cfg.behaviours.forEach(function (b) { colours[b.name] = b.colour; labels[b.name] = b.label; hotkeys[b.hotkey] = b.name; });

    var S = {
      ov: null, vw: null, segs: { items: [], selected: null, ack: null },
      cursor: null, follow: true, range: null, hidden: new Set(keep.hidden || []),
      brush: null, selected: null, prov: null, drag: null, requested: [], lanes: [],
      plotH: 0, width: 0, queue: [], flushing: false, viewTimer: null, cursorSent: 0,
      cursorTimer: null, frame: null, dataDirty: true, message: ""
    };

    // --- DOM -------------------------------------------------------------------------------
    var host = element.querySelector(".nt-host") || element;
    host.innerHTML = "";
    var rootEl = el("div", "nt-root", host);
    // the keys come to the timeline whenever the pointer is used on it, even when another
    // frame (the 3D view) had the focus: pointerdown's preventDefault keeps the browser from
    // moving it, so the timeline takes it itself
    rootEl.tabIndex = -1;
    rootEl.style.outline = "none";
    function takeKeys() {
      if (document.activeElement !== rootEl) rootEl.focus({ preventScroll: true });
    }
    function keysHere() {
      var a = document.activeElement;
      return document.hasFocus() && !(a && a.tagName === "IFRAME");
    }
    rootEl.addEventListener("pointerdown", takeKeys, true);
    rootEl.addEventListener("focusout", function () { setTimeout(function () { schedule(false); }, 0); });
    window.addEventListener("blur", function () { if (element.isConnected) schedule(false); });
    rootEl.setAttribute("data-elem", cfg.elem_id);
    var bar = el("div", "nt-bar", rootEl);
    var zoom = el("span", "nt-zoom", bar);
    [["zoom-out", "\u2212", "Zoom out"], ["zoom-in", "+", "Zoom in"], ["fit", "Fit", "Whole recording"],
     ["left", "\u25c0", "Pan left"], ["right", "\u25b6", "Pan right"]].forEach(function (b) {
      var n = el("button", "nt-btn", zoom);
      n.type = "button"; n.textContent = b[1]; n.title = b[2]; n.setAttribute("data-act", b[0]);
    });
    var laneBox = el("span", "nt-lanes", bar);
    var readout = el("span", "nt-readout", bar);
    var bbar = el("div", "nt-behaviours", rootEl);
    cfg.behaviours.forEach(function (b) {
      var n = el("button", "nt-bhv", bbar);
      n.type = "button"; n.disabled = true;
      n.setAttribute("data-behaviour", b.name);
      n.style.setProperty("--nt-c", b.colour);
      n.title = b.label + " (key " + b.hotkey + ")";
      el("kbd", "", n).textContent = b.hotkey;
      el("span", "", n).textContent = b.label;
    });
    if (cfg.readonly) bbar.style.display = "none";  // a replay: nothing to label
    var main = el("div", "nt-main", rootEl);
    var plotDiv = el("div", "nt-plot", main);
    var titles = el("div", "nt-titles", main);
    var tracks = el("div", "nt-tracks", main);
    var suggTrack = el("div", "nt-track nt-track-sugg", tracks);
    var evTrack = el("div", "nt-track nt-track-ev", tracks);
    var segTrack = el("div", "nt-track nt-track-seg", tracks);
    var overlay = el("div", "nt-overlay", main);
    var brushEl = el("div", "nt-brush", overlay);
    var provEl = el("div", "nt-prov", overlay);
    var cursorEl = el("div", "nt-cursor", overlay);
    var ov = el("div", "nt-overview", rootEl);
    var ovPlot = el("div", "nt-ov-plot", ov);
    var ovSegs = el("div", "nt-ov-segs", ov);
    var ovWin = el("div", "nt-ov-window", ov);
    var ovCursor = el("div", "nt-ov-cursor", ov);
    var status = el("div", "nt-status", rootEl);
    var empty = el("div", "nt-empty", main);
    empty.textContent = "No recording";

    // --- geometry ------------------------------------------------------------------------
    function plotWidth() { return Math.max(50, (main.clientWidth || 800) - MARGIN.l - MARGIN.r); }
    function x2px(t) { var r = S.range; return MARGIN.l + (t - r[0]) / (r[1] - r[0]) * S.width; }
    function px2x(px) { var r = S.range; return r[0] + (px - MARGIN.l) / S.width * (r[1] - r[0]); }
    function duration() { return S.ov ? S.ov.duration_s : 1; }
    function minSpan() { return S.ov ? Math.min(duration(), Math.max(1, 20 * (S.ov.frame_period_s || 0.1))) : 1; }
    function lane(key) { for (var i = 0; i < S.lanes.length; i++) if (S.lanes[i].key === key) return S.lanes[i]; return null; }
    function laneAt(y) {
      for (var i = 0; i < S.lanes.length; i++) {
        var l = S.lanes[i];
        if (y >= MARGIN.t + l.top - GAP / 2 && y < MARGIN.t + l.top + l.h + GAP / 2) return l;
      }
      return null;
    }
    function visibleLaneKeys() {
      var keys = [];
      var avail = S.vw ? S.vw.available : (S.ov ? S.ov.groups : []);
      (avail || []).forEach(function (a) { if (!S.hidden.has(a.key)) keys.push(a.key); });
      return keys;
    }

    function groupHeight() {
      // the joint lanes share what the window's height leaves, so that the labels lane and the
      // time axis stay in sight (at 1366 x 768 too); never under MIN_GROUP px each
      if (!S.vw) return HEIGHT.group;
      var n = S.vw.lanes.filter(function (l) { return !S.hidden.has(l.key); }).length;
      if (!n) return HEIGHT.group;
      var fixed = (S.vw.probabilities && !S.hidden.has("probabilities") ? HEIGHT.probabilities + GAP : 0) +
                  (S.vw.suggestions ? HEIGHT.suggestions + GAP : 0) + (S.vw.events ? HEIGHT.events + GAP : 0) +
                  (cfg.readonly ? 0 : HEIGHT.segments) + MARGIN.t + MARGIN.b + 110;  // overview, buttons, hint
      var room = (window.innerHeight || 1000) * 0.62 - fixed;
      return Math.max(MIN_GROUP, Math.min(HEIGHT.group, Math.floor(room / n - GAP)));
    }

    function layoutLanes() {
      var lanes = [], top = 0, gh = groupHeight();
      function add(key, kind, title, h, data) { lanes.push({ key: key, kind: kind, title: title, top: top, h: h, data: data }); top += h + GAP; }
      if (S.vw) {
        S.vw.lanes.forEach(function (l) { if (!S.hidden.has(l.key)) add(l.key, "group", l.title + (l.decimated ? "" : " \u00b7 every frame"), gh, l); });
        if (S.vw.probabilities && !S.hidden.has("probabilities")) add("probabilities", "probabilities", "NeME probabilities", HEIGHT.probabilities, S.vw.probabilities);
        if (S.vw.suggestions) add("suggestions", "suggestions", "NeME suggestion (red: disagrees with the labels)", HEIGHT.suggestions, S.vw.suggestions);
        if (S.vw.events) add("events", "events", S.vw.events.title || "Events", HEIGHT.events, S.vw.events);
      }
      if (!cfg.readonly) add("segments", "segments", "Labels", HEIGHT.segments, null);
      S.lanes = lanes;
      S.plotH = top - GAP;
    }

    // --- emitting events -----------------------------------------------------------------
    function flush() {
      if (!S.queue.length) { S.flushing = false; return; }
      S.flushing = true;
      props.value = S.queue.shift();
      setTimeout(flush, 25);
    }
    function emit(ev) {
      keep.seq += 1;
      ev.seq = keep.seq;
      if (ev.type === "cursor" || ev.type === "view") {  // only the latest of these matters
        for (var i = 0; i < S.queue.length; i++) if (S.queue[i].type === ev.type) { S.queue[i] = ev; return ev.seq; }
      }
      S.queue.push(ev);
      if (!S.flushing) flush();
      return ev.seq;
    }
    // A page may offer a direct cursor endpoint (an element with data-neme-cursor-endpoint):
    // while dragging, the cursor is POSTed there (a few bytes, no Gradio event), one request
    // in flight and the latest position next, at most one every FAST_MS; only the final
    // position goes through Gradio as a cursor event.
    var fast = { busy: false, next: null, sent: 0 };
    function fastCursor(t) {
      var host = document.querySelector("[data-neme-cursor-endpoint]");
      if (!host || !window.fetch) return false;
      fast.url = host.getAttribute("data-neme-cursor-endpoint");
      fast.next = t;
      if (!fast.busy) postFast();
      return true;
    }
    function postFast() {
      if (fast.next === null) { fast.busy = false; return; }
      fast.busy = true;
      var wait = fast.sent + FAST_MS - Date.now();
      if (wait > 0) { setTimeout(postFast, wait); return; }
      var t = fast.next;
      fast.next = null; fast.sent = Date.now();
      fetch(fast.url + "?t=" + t, { method: "POST", credentials: "same-origin" })
        .catch(function () {}).then(postFast);
    }
    function sendCursor(final) {
      if (S.cursor === null) return;
      if (!final && S.drag && S.drag.kind === "cursor" && fastCursor(round(S.cursor))) return;
      fast.next = null;         // a position still waiting for the endpoint is older than this one
      var now = Date.now();
      clearTimeout(S.cursorTimer);
      if (now - S.cursorSent >= CURSOR_MS) {
        S.cursorSent = now;
        emit({ type: "cursor", t_s: round(S.cursor) });
      } else {
        S.cursorTimer = setTimeout(function () { sendCursor(true); }, CURSOR_MS - (now - S.cursorSent));
      }
    }
    function round(t) { return Math.round(t * 1e4) / 1e4; }
    function requestView() {
      clearTimeout(S.viewTimer);
      S.viewTimer = setTimeout(function () {
        if (!S.range || !S.ov) return;
        var ev = { type: "view", start_s: round(S.range[0]), end_s: round(S.range[1]), width_px: Math.round(S.width), lanes: visibleLaneKeys() };
        S.requested.push(ev);
        if (S.requested.length > 30) S.requested.shift();
        emit(ev);
      }, VIEW_MS);
    }
    function isResponse(v) {
      var tol = Math.max(1e-3, 1e-6 * (v.end_s - v.start_s));
      return S.requested.some(function (r) { return Math.abs(r.start_s - v.start_s) < tol && Math.abs(r.end_s - v.end_s) < tol; });
    }

    // --- view ----------------------------------------------------------------------------
    function setRange(a, b, opts) {
      opts = opts || {};
      var d = duration(), span = clamp(b - a, minSpan(), d);
      var mid = (a + b) / 2;
      if (opts.anchor !== undefined) {  // keep the time under the mouse in place
        var f = (opts.anchor - a) / (b - a);
        a = opts.anchor - f * span;
      } else {
        a = mid - span / 2;
      }
      a = clamp(a, 0, d - span);
      S.range = [a, a + span];
      schedule(false);
      if (opts.request !== false) requestView();
    }
    function zoomBy(f, anchor) {
      if (!S.range) return;
      var r = S.range, c = anchor === undefined ? (r[0] + r[1]) / 2 : anchor;
      setRange(c - (c - r[0]) * f, c + (r[1] - c) * f, { anchor: c });
    }
    function panBy(frac) {
      if (!S.range) return;
      var span = S.range[1] - S.range[0];
      setRange(S.range[0] + frac * span, S.range[1] + frac * span);
    }

    // --- drawing -------------------------------------------------------------------------
    function schedule(data) {
      if (data) S.dataDirty = true;
      if (S.frame) return;
      S.frame = requestAnimationFrame(function () { S.frame = null; draw(); });
    }
    function fontColour() { return getComputedStyle(rootEl).color || "#333"; }

    function drawPlot() {
      layoutLanes();
      var H = S.plotH, traces = [], layout, yi = 0;
      var axes = {};
      S.lanes.forEach(function (l) {
        if (l.kind === "segments" || l.kind === "suggestions" || l.kind === "events") return;
        yi += 1;
        var name = yi === 1 ? "yaxis" : "yaxis" + yi, ref = yi === 1 ? "y" : "y" + yi;
        // the lane's title has its own strip above the data (it was drawn over the curves)
        var dom = [1 - (l.top + l.h) / H, 1 - (l.top + Math.min(TITLE_H, l.h / 3)) / H];
        axes[name] = { domain: dom, anchor: "x", zeroline: false, nticks: 3, tickfont: { size: 9 },
                       fixedrange: true, automargin: false, gridcolor: "rgba(128,128,128,0.15)" };
        if (l.kind === "group") {
          l.data.series.forEach(function (s, k) {
            traces.push({ type: "scatter", mode: "lines", x: s.x || l.data.x, y: s.y, name: s.name, xaxis: "x", yaxis: ref,
                          line: { width: 1, color: PALETTE[k % PALETTE.length] }, hoverinfo: "skip", connectgaps: false });
          });
        } else {
          axes[name].range = [0, 1];
          l.data.classes.forEach(function (c, k) {
            traces.push({ type: "scatter", mode: "lines", x: l.data.x, y: l.data.p[k], name: c, xaxis: "x", yaxis: ref,
                          stackgroup: "p", line: { width: 0 }, fillcolor: colours[c] || PALETTE[k], hoverinfo: "skip" });
          });
        }
      });
      layout = Object.assign({
        width: S.width + MARGIN.l + MARGIN.r, height: H + MARGIN.t + MARGIN.b,
        margin: { l: MARGIN.l, r: MARGIN.r, t: MARGIN.t, b: MARGIN.b, pad: 0 },
        showlegend: false, hovermode: false, dragmode: false,
        paper_bgcolor: "rgba(0,0,0,0)", plot_bgcolor: "rgba(0,0,0,0)",
        font: { size: 10, color: fontColour() },
        xaxis: { range: S.range.slice(), anchor: "free", position: 0, domain: [0, 1], zeroline: false,
                 showgrid: true, gridcolor: "rgba(128,128,128,0.2)", ticks: "outside", ticklen: 4,
                 tickfont: { size: 10 }, fixedrange: true, automargin: false, showline: true }
      }, axes);
      if (yi === 0) layout.yaxis = { visible: false, domain: [0.99, 1], fixedrange: true };
      window.Plotly.react(plotDiv, traces, layout, { staticPlot: true, displayModeBar: false, responsive: false });
      S.plotRange = S.range.slice();
      S.dataDirty = false;
      titles.innerHTML = "";
      S.lanes.forEach(function (l) {
        var n = el("div", "nt-lane-title", titles);
        n.setAttribute("data-lane", l.key);
        n.style.top = (MARGIN.t + l.top) + "px";
        n.style.left = MARGIN.l + "px";
        n.textContent = l.title;
      });
      var sl = lane("suggestions"), gl = lane("segments"), elane = lane("events");
      segTrack.style.display = gl ? "" : "none";
      if (gl) { segTrack.style.top = (MARGIN.t + gl.top) + "px"; segTrack.style.height = gl.h + "px"; }
      evTrack.style.display = elane ? "" : "none";
      if (elane) { evTrack.style.top = (MARGIN.t + elane.top) + "px"; evTrack.style.height = elane.h + "px"; }
      suggTrack.style.display = sl ? "" : "none";
      if (sl) { suggTrack.style.top = (MARGIN.t + sl.top) + "px"; suggTrack.style.height = sl.h + "px"; }
      tracks.style.left = MARGIN.l + "px"; tracks.style.width = S.width + "px";
      main.style.height = (H + MARGIN.t + MARGIN.b) + "px";
    }

    function relayoutRange() {
      if (S.plotRange && S.plotRange[0] === S.range[0] && S.plotRange[1] === S.range[1]) return;
      S.plotRange = S.range.slice();
      window.Plotly.relayout(plotDiv, { "xaxis.range": S.range.slice() });
    }

    function segBox(a, b) {
      var x0 = x2px(a) - MARGIN.l, x1 = x2px(b) - MARGIN.l;
      if (x1 < -2 || x0 > S.width + 2) return null;
      x0 = Math.max(x0, -2); x1 = Math.min(x1, S.width + 2);
      return [x0, Math.max(1, x1 - x0)];
    }

    function disagreements(runs, items) {
      // parts of each suggested run not covered by a label of the same behaviour
      var segs = items.map(function (s) { return [s.start_s, s.end_s, s.behaviour]; }).sort(function (p, q) { return p[0] - q[0]; });
      var out = [], names = S.vw.behaviours;
      runs.forEach(function (r) {
        var a = r[0], b = r[1], name = names[r[2]], t = a;
        for (var i = 0; i < segs.length && t < b; i++) {
          var s = segs[i];
          if (s[1] <= t) continue;
          if (s[0] >= b) break;
          if (s[2] !== name) continue;
          if (s[0] > t) out.push([t, Math.min(s[0], b)]);
          t = Math.max(t, s[1]);
        }
        if (t < b) out.push([t, b]);
      });
      return out;
    }

    function drawTracks() {
      var p = S.prov, sig = [S.range[0], S.range[1], S.width, S.selected, p ? [p.kind, p.index, p.a, p.b].join() : ""].join("|");
      if (S.tracksFor && S.tracksFor.sig === sig && S.tracksFor.segs === S.segs && S.tracksFor.vw === S.vw) return;
      S.tracksFor = { sig: sig, segs: S.segs, vw: S.vw };
      var html = [], items = S.segs.items || [];
      items.forEach(function (s, i) {
        var box = segBox(s.start_s, s.end_s);
        if (!box) return;
        var cls = "nt-seg" + (i === S.selected ? " nt-selected" : "") + (s.source === "model" ? " nt-model" : "") +
                  (s.unsaved ? " nt-unsaved" : "") +
                  (S.prov && S.prov.kind === "resize" && S.prov.index === i ? " nt-editing" : "");
        var label = box[1] > 48 ? (labels[s.behaviour] || s.behaviour) : "";
        html.push('<div class="' + cls + '" data-index="' + i + '" data-behaviour="' + s.behaviour + '" style="left:' +
                  box[0].toFixed(1) + "px;width:" + box[1].toFixed(1) + "px;background:" + (colours[s.behaviour] || "#888") +
                  '" title="' + (labels[s.behaviour] || s.behaviour) + " " + fmt(s.start_s) + " \u2013 " + fmt(s.end_s) +
                  (s.unsaved ? " (not saved)" : "") + '">' + label + "</div>");
      });
      segTrack.innerHTML = html.join("");
      var sugg = S.vw && S.vw.suggestions;
      if (sugg) {
        var sh = [], names = S.vw.behaviours, hh = HEIGHT.suggestions - 10;
        sugg.runs.forEach(function (r) {
          var box = segBox(r[0], r[1]);
          if (!box) return;
          var name = names[r[2]], conf = r[3] === null ? 1 : r[3];
          sh.push('<div class="nt-sugg" data-behaviour="' + name + '" style="left:' + box[0].toFixed(1) + "px;width:" +
                  box[1].toFixed(1) + "px;height:" + Math.max(2, conf * hh).toFixed(1) + "px;background:" + (colours[name] || "#888") +
                  '" title="NeME: ' + (labels[name] || name) + " (" + Math.round(conf * 100) + "%) " + fmt(r[0]) + " \u2013 " + fmt(r[1]) + '"></div>');
        });
        // with no labels there is nothing to disagree with: no strip (it was red end to end)
        (items.length ? disagreements(sugg.runs, items) : []).forEach(function (d) {
          var box = segBox(d[0], d[1]);
          if (box) sh.push('<div class="nt-dis" style="left:' + box[0].toFixed(1) + "px;width:" + box[1].toFixed(1) + 'px"></div>');
        });
        suggTrack.innerHTML = sh.join("");
      }
      var evs = S.vw && S.vw.events;
      evTrack.innerHTML = "";
      if (evs) {
        // the referee's lane: a band for the verdict, a tick and a name per event
        var eh = [], band = segBox(0, duration());
        if (band) eh.push('<div class="nt-ev-band" data-success="' + evs.success + '" style="left:' + band[0].toFixed(1) +
                          "px;width:" + band[1].toFixed(1) + 'px"></div>');
        (evs.items || []).forEach(function (e, k) {
          var x = x2px(e.t_s) - MARGIN.l;
          if (x < -2 || x > S.width + 2) return;
          eh.push('<div class="nt-ev" data-kind="' + esc(e.kind) + '" data-name="' + esc(e.name) + '" data-row="' + (k % 2) + '" style="left:' + x.toFixed(1) +
                  'px" title="' + esc(fmt(e.t_s) + " " + e.name + (e.detail ? ": " + e.detail : "")) + '"><span>' + esc(e.name) + "</span></div>");
        });
        evTrack.innerHTML = eh.join("");
        evTrack.setAttribute("data-success", String(evs.success));
      }
    }

    // who follows the cursor besides the timeline (the camera panel): told when it moves
    keep.listeners = keep.listeners || { cursor: [], scene: [] };
    function tell(kind, v) {
      keep.listeners[kind].forEach(function (fn) { try { fn(v); } catch (err) { console.error(err); } });
    }
    function drawOverlays() {
      if (S.cursor !== S.told) { S.told = S.cursor; tell("cursor", S.cursor); }
      var top = MARGIN.t, bottom = MARGIN.t + S.plotH;
      // cursor
      if (S.cursor !== null && S.cursor >= S.range[0] && S.cursor <= S.range[1]) {
        cursorEl.style.display = "block";
        cursorEl.style.left = x2px(S.cursor).toFixed(1) + "px";
        cursorEl.style.top = top + "px"; cursorEl.style.height = (bottom - top + MARGIN.b) + "px";
      } else cursorEl.style.display = "none";
      // range selection
      if (S.brush) {
        var b = segBox(S.brush[0], S.brush[1]);
        brushEl.style.display = b ? "block" : "none";
        if (b) { brushEl.style.left = (MARGIN.l + b[0]) + "px"; brushEl.style.width = b[1] + "px"; brushEl.style.top = top + "px"; brushEl.style.height = (bottom - top) + "px"; }
      } else brushEl.style.display = "none";
      // provisional edit
      var p = S.prov, gl = lane("segments");
      if (p && gl && Date.now() < p.until) {
        var pb = segBox(p.a, p.b);
        provEl.style.display = pb ? "block" : "none";
        if (pb) {
          provEl.style.left = (MARGIN.l + pb[0]) + "px"; provEl.style.width = pb[1] + "px";
          provEl.style.top = (MARGIN.t + gl.top) + "px"; provEl.style.height = gl.h + "px";
          provEl.style.borderColor = colours[p.behaviour] || "#333";
          provEl.setAttribute("data-kind", p.kind);
        }
      } else {
        if (p) { S.prov = null; schedule(false); }
        provEl.style.display = "none";
      }
      // overview window and cursor
      var ovW = ov.clientWidth - MARGIN.l - MARGIN.r, d = duration();
      var oa = MARGIN.l + S.range[0] / d * ovW, ob = MARGIN.l + S.range[1] / d * ovW;
      ovWin.style.left = oa.toFixed(1) + "px"; ovWin.style.width = Math.max(3, ob - oa).toFixed(1) + "px";
      if (S.cursor !== null) { ovCursor.style.display = "block"; ovCursor.style.left = (MARGIN.l + S.cursor / d * ovW).toFixed(1) + "px"; }
      else ovCursor.style.display = "none";
      // buttons, readout, status
      var can = !!S.brush || S.selected !== null;
      bbar.querySelectorAll(".nt-bhv").forEach(function (n) { n.disabled = !can; });
      readout.textContent = "view " + fmt(S.range[0]) + " \u2013 " + fmt(S.range[1]) + " of " + fmt(d) +
                            (S.cursor !== null ? " \u00b7 cursor " + fmt(S.cursor) : "");
      var msg = S.message;
      if (!msg) {
        if (S.brush && !keysHere()) msg = "Selected " + secs(S.brush[0]) + " \u2013 " + secs(S.brush[1]) + ": the keys are with the 3D view; click a behaviour below, or click the timeline and press 1\u20137.";
        else if (S.brush) msg = "Selected " + secs(S.brush[0]) + " \u2013 " + secs(S.brush[1]) + ": press 1\u20137 or click a behaviour (Esc cancels).";
        else if (S.selected !== null && S.segs.items[S.selected]) {
          var s = S.segs.items[S.selected];
          msg = "Segment " + (S.selected + 1) + ": " + (labels[s.behaviour] || s.behaviour) + " " + secs(s.start_s) + " \u2013 " + secs(s.end_s) +
                ". Drag its edges; 1\u20137 relabels, Delete removes, s splits at the cursor.";
        } else msg = "Drag across the lanes to select a range; click a segment to select it; wheel zooms, shift+wheel or the overview pans; click the time axis to move the cursor; ? lists every key.";
      }
      status.textContent = msg;
    }

    function drawOverview() {
      if (!S.ov) return;
      var d = duration(), ovW = Math.max(50, ov.clientWidth - MARGIN.l - MARGIN.r);
      window.Plotly.react(ovPlot, [{ type: "scatter", mode: "lines", x: S.ov.x, y: S.ov.activity, fill: "tozeroy",
                                     line: { width: 1, color: "rgba(120,120,120,0.9)" }, fillcolor: "rgba(120,120,120,0.3)", hoverinfo: "skip" }],
        { width: ovW + MARGIN.l + MARGIN.r, height: 56, margin: { l: MARGIN.l, r: MARGIN.r, t: 2, b: 16, pad: 0 },
          showlegend: false, hovermode: false, dragmode: false, paper_bgcolor: "rgba(0,0,0,0)", plot_bgcolor: "rgba(0,0,0,0)",
          font: { size: 9, color: fontColour() },
          xaxis: { range: [0, d], fixedrange: true, showgrid: false, zeroline: false, ticks: "outside", ticklen: 3 },
          yaxis: { domain: [0.4, 1], visible: false, fixedrange: true } },
        { staticPlot: true, displayModeBar: false, responsive: false });
      drawOverviewSegments();
    }
    function drawOverviewSegments() {
      if (!S.ov) return;
      var d = duration(), ovW = Math.max(50, ov.clientWidth - MARGIN.l - MARGIN.r), html = [];
      ovSegs.style.left = MARGIN.l + "px"; ovSegs.style.width = ovW + "px";
      (S.segs.items || []).forEach(function (s) {
        var a = s.start_s / d * ovW, w = Math.max(1, (s.end_s - s.start_s) / d * ovW);
        html.push('<div class="nt-ov-seg" style="left:' + a.toFixed(1) + "px;width:" + w.toFixed(1) + "px;background:" + (colours[s.behaviour] || "#888") + '"></div>');
      });
      ovSegs.innerHTML = html.join("");
    }

    function draw() {
      if (!S.ov || !S.range) {
        empty.style.display = "block";
        return;
      }
      empty.style.display = "none";
      var t0 = performance.now();
      if (S.dataDirty) { drawPlot(); S.msPlot = performance.now() - t0; }
      else { relayoutRange(); S.msRange = performance.now() - t0; }
      drawTracks();
      drawOverlays();
      S.msDraw = performance.now() - t0;
    }

    // --- lane checkboxes -----------------------------------------------------------------
    function drawLaneBoxes() {
      var avail = S.vw ? S.vw.available : (S.ov ? S.ov.groups : []);
      var sig = JSON.stringify([avail, Array.from(S.hidden)]);
      if (sig === S.laneSig) return;
      S.laneSig = sig;
      laneBox.innerHTML = "";
      (avail || []).forEach(function (a) {
        var lab = el("label", "nt-lane-toggle", laneBox);
        var box = el("input", "", lab);
        box.type = "checkbox"; box.checked = !S.hidden.has(a.key); box.setAttribute("data-lane", a.key);
        el("span", "", lab).textContent = a.title.replace(/ \(.*\)$/, "");
        box.addEventListener("change", function () {
          if (box.checked) S.hidden.delete(a.key); else S.hidden.add(a.key);
          keep.hidden = Array.from(S.hidden);
          S.laneSig = JSON.stringify([avail, keep.hidden]);
          schedule(true);
          requestView();
        });
      });
    }

    // --- props from Python ---------------------------------------------------------------
    function onOverview(v) {
      var changed = !S.ov || !v || S.ov.id !== v.id || S.ov.t0 !== v.t0 || S.ov.frames !== v.frames;
      S.ov = v || null;
      if (changed) { S.range = null; S.brush = null; S.selected = null; S.prov = null; S.requested = []; }
      if (S.vw && S.ov && (S.vw.t0 !== S.ov.t0 || S.vw.recording_id !== S.ov.id)) S.vw = null;
      drawLaneBoxes();
      drawOverview();
      schedule(true);
    }
    function onView(v) {
      if (!v) return;
      if (S.ov && (v.t0 !== S.ov.t0 || v.recording_id !== S.ov.id)) return;  // another recording's
      var response = isResponse(v);
      S.vw = v;
      if (!response) {
        S.hidden = new Set(v.hidden || []);
        keep.hidden = Array.from(S.hidden);
      }
      if (!S.range || !response) S.range = [v.start_s, v.end_s];
      drawLaneBoxes();
      schedule(true);
      if (!response && Math.abs(v.width_px - S.width) > 0.15 * S.width) requestView();
    }
    function onSegments(v) {
      v = v || { items: [], selected: null, ack: null };
      S.segs = { items: v.items || [], selected: v.selected === undefined ? null : v.selected, ack: v.ack };
      S.selected = S.segs.selected;
      if (S.prov && (v.ack === null || v.ack === undefined || (S.prov.seq && v.ack >= S.prov.seq))) S.prov = null;
      S.message = "";
      drawOverviewSegments();
      schedule(false);
    }
    function onCursor(v) {
      if (!v || (S.drag && S.drag.kind === "cursor")) return;
      S.cursor = v.t_s === undefined ? null : v.t_s;
      S.follow = v.follow !== false;
      if (S.follow && S.cursor !== null && S.range && (S.cursor < S.range[0] || S.cursor > S.range[1])) {
        var span = S.range[1] - S.range[0];
        setRange(S.cursor - 0.1 * span, S.cursor + 0.9 * span);
      }
      schedule(false);
    }
    // The page follows its 3D scene by asking it, not through Gradio: the main timeline polls
    // /scene-state/<key> (4 times a second while it plays, twice otherwise), moves its cursor
    // when the scene moved by itself (playing, stepping) on its recording, and writes the line
    // under the view (whatever tab is shown).
    var follow = { last: null, busy: false, playing: false };
    function pollScene() {
      setTimeout(pollScene, follow.playing ? 250 : 500);
      // the page's main timeline follows (the replay's follows through its own tab)
      if (document.hidden || follow.busy || cfg.readonly || !window.fetch) return;
      var host = document.querySelector("[data-neme-cursor-endpoint]");
      if (!host) return;
      var url = host.getAttribute("data-neme-cursor-endpoint").replace("/scene-cursor/", "/scene-state/");
      follow.busy = true;
      fetch(url, { credentials: "same-origin" })
        .then(function (r) { return r.ok ? r.json() : null; })
        .then(function (st) {
          follow.busy = false;
          if (!st) return;
          follow.playing = !!st.playing;
          tell("scene", st);
          var line = document.querySelector("#neme-frame");
          if (line) {
            var box = line.querySelector(".prose") || line;
            if (box.textContent !== st.line) box.textContent = st.line;
          }
          var seen = st.recording_id + "|" + st.frame + "|" + st.n_frames;
          if (seen === follow.last) return;
          follow.last = seen;
          if (st.source === "timeline" || !st.n_frames) return;  // the timeline moved it there
          if (S.ov && S.ov.id && st.recording_id && st.recording_id !== S.ov.id) return;
          onCursor({ t_s: st.t_s, follow: true });
        })
        .catch(function () { follow.busy = false; });
    }
    setTimeout(pollScene, 500);
    var handlers = { overview: onOverview, view: onView, segments: onSegments, cursor: onCursor };
    names.forEach(function (k) {
      watch(k, function () {
        var v = decode(props[k]);
        keep.props[k] = v;
        handlers[k](v);
      });
    });

    // --- pointer interactions ------------------------------------------------------------
    function local(e, node) { var r = node.getBoundingClientRect(); return { x: e.clientX - r.left, y: e.clientY - r.top }; }
    function segmentAt(x) {
      var t = px2x(x), items = S.segs.items || [];
      for (var i = 0; i < items.length; i++) if (items[i].start_s <= t && t < items[i].end_s) return i;
      return null;
    }
    function edgeAt(x) {
      var items = S.segs.items || [], best = null, bestD = EDGE_PX + 1;
      items.forEach(function (s, i) {
        [["start", s.start_s], ["end", s.end_s]].forEach(function (e) {
          var d = Math.abs(x2px(e[1]) - x) - (i === S.selected ? 2 : 0);
          if (d < bestD) { bestD = d; best = { index: i, edge: e[0] }; }
        });
      });
      return best;
    }
    function neighbours(i) {
      var items = S.segs.items, s = items[i], lo = 0, hi = duration();
      items.forEach(function (o, j) {
        if (j === i) return;
        if (o.end_s <= s.start_s + 1e-9) lo = Math.max(lo, o.end_s);
        if (o.start_s >= s.end_s - 1e-9) hi = Math.min(hi, o.start_s);
      });
      return [lo, hi];
    }

    overlay.addEventListener("pointerdown", function (e) {
      if (!S.range || e.button !== 0) return;
      W.active = cfg.elem_id;
      var p = local(e, main);
      if (p.x < MARGIN.l - 4 || p.x > MARGIN.l + S.width + 4) return;
      overlay.setPointerCapture(e.pointerId);
      e.preventDefault();
      var l = laneAt(p.y), t = clamp(px2x(p.x), 0, duration());
      S.message = "";
      if (p.y > MARGIN.t + S.plotH + GAP / 2 || (cfg.readonly && !e.shiftKey)) {
        S.drag = { kind: "cursor" };
        S.cursor = t; sendCursor(false); schedule(false);
      } else if (e.shiftKey) {
        S.drag = { kind: "pan", x0: p.x, range: S.range.slice() };
      } else if (l && l.kind === "segments" && edgeAt(p.x)) {
        var h = edgeAt(p.x), s = S.segs.items[h.index];
        S.drag = { kind: "resize", x0: p.x, index: h.index, edge: h.edge, moved: false, limits: neighbours(h.index) };
        S.prov = { kind: "resize", index: h.index, a: s.start_s, b: s.end_s, behaviour: s.behaviour, until: Infinity };
      } else {
        S.drag = { kind: "brush", x0: p.x, t0: t, moved: false, lane: l ? l.kind : null };
      }
    });
    overlay.addEventListener("pointermove", function (e) {
      var p = local(e, main), d = S.drag;
      if (!d) {
        var l = S.range ? laneAt(p.y) : null;
        overlay.style.cursor = (l && l.kind === "segments" && edgeAt(p.x)) ? "ew-resize" :
                               (p.y > MARGIN.t + S.plotH + GAP / 2 ? "pointer" : "crosshair");
        return;
      }
      var t = clamp(px2x(p.x), 0, duration());
      if (d.kind === "cursor") { S.cursor = t; sendCursor(false); schedule(false); }
      else if (d.kind === "pan") {
        var dt = (p.x - d.x0) / S.width * (d.range[1] - d.range[0]);
        setRange(d.range[0] - dt, d.range[1] - dt);
      } else if (d.kind === "resize") {
        if (Math.abs(p.x - d.x0) >= CLICK_PX) d.moved = true;
        if (!d.moved) return;
        var fp = S.ov.frame_period_s || 0.1;
        if (d.edge === "start") S.prov.a = clamp(t, d.limits[0], S.prov.b - fp);
        else S.prov.b = clamp(t, S.prov.a + fp, d.limits[1]);
        schedule(false);
      } else if (d.kind === "brush") {
        if (Math.abs(p.x - d.x0) >= CLICK_PX) d.moved = true;
        if (d.moved) { S.brush = [Math.min(d.t0, t), Math.max(d.t0, t)]; schedule(false); }
      }
    });
    function endDrag(e) {
      var d = S.drag;
      if (!d) return;
      S.drag = null;
      var p = local(e, main);
      if (d.kind === "cursor") sendCursor(true);
      else if (d.kind === "resize") {
        if (d.moved) {
          S.prov.until = Date.now() + PROVISIONAL_MS;
          S.prov.seq = emit({ type: "resize", index: d.index, start_s: round(S.prov.a), end_s: round(S.prov.b) });
        } else { S.prov = null; select(d.index); }
      } else if (d.kind === "brush" && !d.moved) {
        S.brush = null;
        if (d.lane === "segments") select(segmentAt(p.x));
        else { S.cursor = d.t0; sendCursor(true); }
      }
      schedule(false);
    }
    overlay.addEventListener("pointerup", endDrag);
    overlay.addEventListener("pointercancel", endDrag);
    overlay.addEventListener("wheel", function (e) {
      if (!S.range) return;
      e.preventDefault();
      var dy = e.deltaY * (e.deltaMode === 1 ? 16 : e.deltaMode === 2 ? 400 : 1);
      var dx = e.deltaX * (e.deltaMode === 1 ? 16 : 1);
      if (e.shiftKey || Math.abs(dx) > Math.abs(dy)) { panBy((Math.abs(dx) > Math.abs(dy) ? dx : dy) / 600); return; }
      var p = local(e, main);
      zoomBy(Math.exp(dy * 0.0015), clamp(px2x(p.x), 0, duration()));
    }, { passive: false });

    function select(i) {
      if (i === S.selected) return;
      S.selected = i;
      emit({ type: "select", index: i });
      schedule(false);
    }

    // overview: drag the window box, or click to centre the view there
    ov.addEventListener("pointerdown", function (e) {
      if (!S.range || e.button !== 0) return;
      W.active = cfg.elem_id;
      var p = local(e, ov), ovW = ov.clientWidth - MARGIN.l - MARGIN.r, d = duration();
      var t = (p.x - MARGIN.l) / ovW * d, span = S.range[1] - S.range[0];
      if (!(t >= S.range[0] && t <= S.range[1])) setRange(t - span / 2, t + span / 2);
      ov.setPointerCapture(e.pointerId);
      e.preventDefault();
      S.drag = { kind: "ovpan", x0: p.x, range: S.range.slice() };
    });
    ov.addEventListener("pointermove", function (e) {
      var d = S.drag;
      if (!d || d.kind !== "ovpan") return;
      var p = local(e, ov), ovW = ov.clientWidth - MARGIN.l - MARGIN.r;
      var dt = (p.x - d.x0) / ovW * duration();
      setRange(d.range[0] + dt, d.range[1] + dt);
    });
    ov.addEventListener("pointerup", function () { if (S.drag && S.drag.kind === "ovpan") S.drag = null; });
    ov.addEventListener("wheel", function (e) {
      if (!S.range) return;
      e.preventDefault();
      zoomBy(Math.exp(e.deltaY * (e.deltaMode === 1 ? 16 : 1) * 0.0015));
    }, { passive: false });

    // buttons
    bar.addEventListener("click", function (e) {
      var b = e.target.closest("[data-act]");
      if (!b || !S.range) return;
      var act = b.getAttribute("data-act");
      if (act === "zoom-in") zoomBy(0.5);
      else if (act === "zoom-out") zoomBy(2);
      else if (act === "fit") setRange(0, duration());
      else if (act === "left") panBy(-0.5);
      else if (act === "right") panBy(0.5);
    });
    bbar.addEventListener("click", function (e) {
      var b = e.target.closest("[data-behaviour]");
      if (b) choose(b.getAttribute("data-behaviour"));
    });

    function choose(name) {
      if (cfg.readonly) return;
      if (S.brush) {
        var a = S.brush[0], b = S.brush[1];
        S.brush = null;
        var seq = emit({ type: "create", start_s: round(a), end_s: round(b), behaviour: name });
        S.prov = { kind: "create", a: a, b: b, behaviour: name, seq: seq, until: Date.now() + PROVISIONAL_MS };
      } else if (S.selected !== null) {
        emit({ type: "relabel", index: S.selected, behaviour: name });
      } else {
        S.message = "Select a range (drag across the lanes) or a segment first.";
      }
      schedule(false);
    }

    // "?": every key and gesture of the timeline, on top of it
    var help = el("div", "nt-help", rootEl);
    help.style.display = "none";
    (function () {
      var rows = Object.keys(hotkeys).sort().map(function (k) {
        return ["<kbd>" + k + "</kbd>", "label the selection (or relabel the selected segment): " + labels[hotkeys[k]]];
      }).concat([
        ["drag", "across the lanes: select a range; a segment's edge: resize it"],
        ["click", "a segment: select it; the time axis: move the cursor"],
        ["<kbd>Delete</kbd> <kbd>Backspace</kbd>", "remove the selected segment"],
        ["<kbd>s</kbd>", "split the segment under the cursor at the cursor"],
        ["<kbd>Ctrl</kbd>+<kbd>Z</kbd> / <kbd>Ctrl</kbd>+<kbd>Y</kbd>", "undo / redo (every edit is saved as a version)"],
        ["<kbd>+</kbd> <kbd>-</kbd>, wheel", "zoom"],
        ["<kbd>\u2190</kbd> <kbd>\u2192</kbd>, shift+wheel", "pan (or drag the overview)"],
        ["<kbd>Esc</kbd>", "cancel the selection; close this sheet"],
        ["<kbd>?</kbd>", "show or hide this sheet"]
      ]);
      help.innerHTML = "<b>Timeline keys</b> (after using the pointer on the timeline)<table>" +
        rows.map(function (r) { return "<tr><td>" + r[0] + "</td><td>" + r[1] + "</td></tr>"; }).join("") + "</table>";
    })();
    function toggleHelp(show) {
      var on = show === undefined ? help.style.display === "none" : show;
      help.style.display = on ? "" : "none";
    }

    // keyboard: while the page has focus and no text field is focused
    function onKey(e) {
      if (!element.isConnected) { document.removeEventListener("keydown", onKey); return; }
      if (W.active && W.active !== cfg.elem_id) return;
      if (!S.range || typing(e.target) || !rootEl.offsetParent) return;
      var k = e.key;
      if (e.ctrlKey || e.metaKey) {
        var lk = (k || "").toLowerCase();
        if (lk === "z" && !e.altKey) { emit({ type: e.shiftKey ? "redo" : "undo" }); e.preventDefault(); }
        else if (lk === "y" && !e.altKey) { emit({ type: "redo" }); e.preventDefault(); }
        return;
      }
      if (e.altKey) return;
      if (k === "?") { toggleHelp(); e.preventDefault(); return; }
      if (hotkeys[k]) { choose(hotkeys[k]); e.preventDefault(); }
      else if ((k === "Delete" || k === "Backspace") && S.selected !== null) { emit({ type: "delete", index: S.selected }); e.preventDefault(); }
      else if (k === "s" || k === "S") {
        var items = S.segs.items || [], i = S.selected, c = S.cursor;
        if (c === null) { S.message = "Put the cursor (click the time axis) inside a segment to split it."; }
        else {
          if (i === null || !(items[i] && items[i].start_s < c && c < items[i].end_s)) {
            i = null;
            items.forEach(function (s, j) { if (s.start_s < c && c < s.end_s) i = j; });
          }
          if (i === null) S.message = "The cursor is not inside a segment.";
          else emit({ type: "split", index: i, t_s: round(c) });
        }
        e.preventDefault();
      } else if (k === "Escape") {
        if (help.style.display !== "none") { toggleHelp(false); return; }
        S.brush = null;
        if (S.selected !== null) select(null);
      } else if (k === "+" || k === "=") zoomBy(0.5);
      else if (k === "-") zoomBy(2);
      else if (k === "ArrowLeft") panBy(-0.25);
      else if (k === "ArrowRight") panBy(0.25);
      else return;
      schedule(false);
    }
    document.addEventListener("keydown", onKey);

    // width changes
    function measure() {
      var w = plotWidth();
      if (Math.abs(w - S.width) < 1) return false;
      var old = S.width;
      S.width = w;
      if (old && S.range && Math.abs(w - old) > 0.1 * old) requestView();
      return true;
    }
    measure();
    if (window.ResizeObserver) {
      new ResizeObserver(function () { if (measure()) { drawOverview(); schedule(true); } }).observe(main);
    }
    // the lanes' heights follow the window's (see groupHeight)
    var lastH = window.innerHeight;
    window.addEventListener("resize", function () {
      if (!element.isConnected || Math.abs(window.innerHeight - lastH) < 8) return;
      lastH = window.innerHeight;
      schedule(true);
    });

    // debugging and tests: what is drawn
    keep.api = {
      stats: function () {
        var pts = 0, visible = 0;
        (plotDiv.data || []).forEach(function (tr) {
          pts += tr.x.length;
          if (tr.yaxis === "y" && tr === plotDiv.data[0]) {
            for (var i = 0; i < tr.x.length; i++) if (tr.x[i] >= S.range[0] && tr.x[i] <= S.range[1]) visible += 1;
          }
        });
        return { range: S.range && S.range.slice(), width: S.width, lanes: S.lanes.map(function (l) { return l.key; }),
                 points: pts, first_lane_visible_points: visible, traces: (plotDiv.data || []).length,
                 selected: S.selected, brush: S.brush, cursor: S.cursor, segments: (S.segs.items || []).length,
                 seq: keep.seq, hidden: Array.from(S.hidden),
                 ms: { plot: S.msPlot, range: S.msRange, draw: S.msDraw } };
      },
      setRange: function (a, b) { setRange(a, b); },
      x2px: function (t) { return x2px(t); },
      // for the panels that follow the cursor and move it (the camera panel)
      recording: function () { return S.ov ? S.ov.id : null; },
      cursor: function () { return S.cursor; },
      duration: function () { return duration(); },
      // move the cursor as the timeline would: while dragging (final false) straight to the
      // scene, at the end (final true) as a cursor event; the view pages along
      setCursor: function (t, final) {
        if (!S.ov) return;
        t = clamp(t, 0, duration());
        onCursor({ t_s: t, follow: true });
        if (final || !fastCursor(round(t))) sendCursor(true);
        schedule(false);
      },
      on: function (kind, fn) { keep.listeners[kind].push(fn); }
    };
    if (cfg.camera && window.NemeCamera) window.NemeCamera.attach(keep.api);

    // start from what the page already has (a re-mounted component keeps its state)
    if (keep.props.overview) onOverview(keep.props.overview);
    if (keep.props.segments) onSegments(keep.props.segments);
    if (keep.props.view) onView(keep.props.view);
    if (keep.props.cursor) onCursor(keep.props.cursor);
    schedule(true);
  }

  window.NemeTimeline = { mount: mount, version: 1 };
})();
