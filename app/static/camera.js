/* The camera panel: the recording's camera frame at the timeline's cursor, and a scrubber that
 * moves the cursor (and with it the 3D view).
 *
 * The panel is the page's element #neme-camera; the main timeline attaches it
 * (NemeCamera.attach(api), see timeline.js). When the timeline's recording changes the panel
 * asks /camera/<recording> for its streams and hides itself when there are none. Every cursor
 * move asks /camera/<recording>/<stream>?t=<s> for the frame shown there (the latest at or
 * before the cursor, chosen by the server): one request in flight, the latest position next,
 * so a fast scrub shows as many frames as the server can decode and no stale one last. While
 * the scene plays, the panel runs its own clock from the scene's state (time, speed) and asks
 * for frames as fast as they come, so the video plays at 1x between the scene's reports.
 * Scrubbing the panel (its slider, the frame buttons, the arrow keys on the image) asks for
 * a frame by number and moves the cursor to that frame's time.
 */
(function () {
  "use strict";
  var C = { api: null, host: null };

  function el(tag, cls, parent, text) {
    var n = document.createElement(tag);
    if (cls) n.className = cls;
    if (text) n.textContent = text;
    if (parent) parent.appendChild(n);
    return n;
  }
  function root() {
    return ((window.gradio_config && window.gradio_config.root) || "").replace(/\/$/, "");
  }

  function build(host) {
    host.innerHTML = "";
    var head = el("div", "nc-head", host);
    C.title = el("span", "nc-title", head, "Camera");
    C.select = el("select", "nc-stream", head);
    C.select.title = "camera stream";
    C.caption = el("span", "nc-caption", head);
    var box = el("div", "nc-box", host);
    C.img = el("img", "nc-image", box);
    C.img.alt = "camera frame at the cursor";
    C.img.tabIndex = 0;
    var row = el("div", "nc-controls", host);
    C.prev = el("button", "nc-prev", row, "\u25c0");
    C.prev.title = "previous camera frame (\u2190 on the image)";
    C.scrub = el("input", "nc-scrub", row);
    C.scrub.type = "range"; C.scrub.min = "0"; C.scrub.step = "1"; C.scrub.value = "0";
    C.scrub.title = "scrub the camera: the timeline and the 3D view follow";
    C.next = el("button", "nc-next", row, "\u25b6");
    C.next.title = "next camera frame (\u2192 on the image)";
    C.notes = el("div", "nc-notes", host);

    C.select.addEventListener("change", function () { choose(C.select.value); });
    C.scrub.addEventListener("input", function () { byFrame(+C.scrub.value, false); });
    C.scrub.addEventListener("change", function () { byFrame(+C.scrub.value, true); });
    C.prev.addEventListener("click", function () { step(-1); });
    C.next.addEventListener("click", function () { step(1); });
    C.img.addEventListener("keydown", function (e) {
      if (e.key === "ArrowLeft" || e.key === "ArrowRight") {
        e.preventDefault(); e.stopPropagation();
        step(e.key === "ArrowLeft" ? -1 : 1);
      }
    });
  }

  // --- the streams of the recording ----------------------------------------------------------
  function load(rec) {
    C.rec = rec; C.streams = []; C.stream = null; C.shown = null;
    if (!rec) { hide(); return; }
    fetch(root() + "/camera/" + encodeURIComponent(rec), { credentials: "same-origin" })
      .then(function (r) { return r.ok ? r.json() : { streams: [] }; })
      .then(function (d) {
        if (C.rec !== rec) return;
        C.streams = (d.streams || []).filter(function (s) { return !s.error; });
        var broken = (d.streams || []).filter(function (s) { return s.error; });
        if (!C.streams.length) { hide(broken); return; }
        C.select.innerHTML = "";
        C.streams.forEach(function (s) { var o = el("option", "", C.select, s.name); o.value = s.name; });
        C.select.style.display = C.streams.length > 1 ? "" : "none";
        C.host.hidden = false;
        C.host.setAttribute("data-recording", rec);
        choose(C.streams[0].name, broken);
      })
      .catch(function () { hide(); });
  }
  function hide(broken) {
    C.host.hidden = !(broken && broken.length);
    C.host.removeAttribute("data-frame");
    C.notes.textContent = broken && broken.length ? "camera: " + broken.map(function (s) { return s.error; }).join("; ") : "";
    if (broken && broken.length) { C.img.removeAttribute("src"); C.caption.textContent = "unreadable"; }
  }
  function choose(name, broken) {
    C.stream = C.streams.filter(function (s) { return s.name === name; })[0] || null;
    if (!C.stream) return;
    C.select.value = name;
    C.title.textContent = "Camera";
    C.scrub.max = String(C.stream.frames - 1);
    var notes = (C.stream.problems || []).slice();
    (broken || []).forEach(function (s) { notes.push(s.error); });
    C.notes.textContent = notes.length ? "import: " + notes.join(" \u00b7 ") : "";
    C.shown = null;
    var t = C.api && C.api.cursor();
    want({ t: t === null || t === undefined ? 0 : t });
  }

  // --- frames: one request in flight, the latest wish next -----------------------------------
  function want(w) { C.wish = w; if (!C.busy) fetchNext(); }
  function fetchNext() {
    var w = C.wish;
    if (!w || !C.stream || !C.rec) { C.busy = false; return; }
    C.wish = null; C.busy = true;
    var q = w.frame !== undefined ? "frame=" + w.frame : "t=" + w.t;
    if (C.shown && w.move === undefined) q += "&have=" + C.shown.frame;  // 204: still that one
    var rec = C.rec, name = C.stream.name;
    var url = root() + "/camera/" + encodeURIComponent(rec) + "/" + encodeURIComponent(name) + "?" + q;
    fetch(url, { credentials: "same-origin" })
      .then(function (r) {
        if (!r.ok) throw new Error("HTTP " + r.status);
        var info = {
          frame: +r.headers.get("X-Neme-Frame"), n: +r.headers.get("X-Neme-Frames"),
          t: +r.headers.get("X-Neme-Frame-Time"), log: r.headers.get("X-Neme-Source-Index")
        };
        if (r.status === 204) return { info: info, blob: null };
        return r.blob().then(function (b) { return { info: info, blob: b }; });
      })
      .then(function (res) {
        if (rec === C.rec && C.stream && name === C.stream.name && res.blob) show(res.info, res.blob, w);
      })
      .catch(function (e) { C.caption.textContent = "no frame (" + e.message + ")"; })
      .then(function () { C.busy = false; C.shown_at = performance.now(); fetchNext(); });
  }
  function show(info, blob, w) {
    var url = URL.createObjectURL(blob), old = C.url;
    C.url = url;
    C.img.onload = function () { if (old) URL.revokeObjectURL(old); };
    C.img.src = url;
    C.shown = info;
    C.frames = (C.frames || 0) + 1;
    C.host.setAttribute("data-frame", String(info.frame));
    C.host.setAttribute("data-frame-time", String(info.t));
    C.host.setAttribute("data-shown", String(C.frames));
    if (document.activeElement !== C.scrub) C.scrub.value = String(info.frame);
    C.caption.textContent = "frame " + info.frame + " / " + (info.n - 1) + " \u00b7 t = " +
      info.t.toFixed(3) + " s \u00b7 log frame " + info.log;
    if (w.move !== undefined) {  // the panel was scrubbed: the cursor goes to the frame's time
      C.moved = info.t;
      C.api.setCursor(info.t, w.move);
    }
  }
  function byFrame(k, final) {
    if (!C.stream) return;
    k = Math.max(0, Math.min(C.stream.frames - 1, k));
    want({ frame: k, move: !!final });
  }
  function step(d) {
    var k = C.shown ? C.shown.frame : 0;
    byFrame(k + d, true);
  }

  // --- following the cursor and playback -----------------------------------------------------
  function onCursor(t) {
    if (t === null || t === undefined || !C.stream) return;
    if (C.moved !== undefined && Math.abs(t - C.moved) < 1e-6) return;  // where the panel put it
    C.moved = undefined;
    if (!C.play) want({ t: t });
  }
  function onScene(st) {
    var rec = C.api && C.api.recording();
    if (rec !== C.rec) load(rec);
    if (st.playing && st.recording_id === C.rec) {
      var first = !C.play, now = performance.now(), speed = st.speed || 1;
      // the scene reports the time of its frame (a tenth of a second apart): keep the panel's
      // own clock unless it drifted, so the video never steps back between two reports
      var drift = first ? Infinity : Math.abs(C.play.t + (now - C.play.at) / 1000 * C.play.speed - st.t_s);
      if (drift > 0.25 || speed !== C.play.speed) C.play = { t: st.t_s, at: now, speed: speed };
      if (first) requestAnimationFrame(tick);
    } else C.play = null;
  }
  function tick() {
    if (!C.play) return;
    if (!C.busy) {
      var t = C.play.t + (performance.now() - C.play.at) / 1000 * C.play.speed;
      want({ t: Math.round(t * 1e4) / 1e4 });
    }
    requestAnimationFrame(tick);
  }

  function attach(api) {
    var host = document.getElementById("neme-camera");
    if (!host) return;
    var first = !C.api;
    C.api = api;
    if (C.host !== host) { C.host = host; build(host); C.rec = undefined; }
    if (first) {
      api.on("cursor", onCursor);
      api.on("scene", onScene);
      // the recording shows up with the timeline's overview: look for it until it does
      setInterval(function () { var r = C.api.recording(); if (r !== C.rec) load(r); }, 500);
    }
    var r = api.recording();
    if (r !== C.rec) load(r);
  }

  window.NemeCamera = {
    attach: attach,
    stats: function () {
      return { recording: C.rec, stream: C.stream && C.stream.name, shown: C.shown, frames_shown: C.frames || 0,
               playing: !!C.play };
    }
  };
})();
