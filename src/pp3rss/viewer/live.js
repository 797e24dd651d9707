/* pp3rss live page (pp3rss serve --view): the robot as serve drives it, over a WebSocket.
 *
 * Runs after viewer.js on a page of one sample (the park pose).  It connects to ws://HOST:PORT/ws
 * of the page's own origin; serve sends the newest state a few tens of times a second as JSON
 * (pp3rss.viewer.live.snapshot):
 *   {"seq", "t" [s], "state" (0..5), "state_name", "flags", "flag_names": [...],
 *    "pose": [6] and "theta": [3] of what is shown (the simulated rig with --plant, else the
 *    set-point), "shown": "plant" | "set-points", "setpoint_pose": [6], "q": [6],
 *    "counts": {ticks, late, refused, limited, violations, ...}}
 * and each is drawn with window.pp3rss.setPose.  The buttons send {"command": "start" | "stop" |
 * "e-stop"}, which serve takes as it takes a control datagram.  Nothing else is fetched (the
 * page's Content-Security-Policy allows only its own origin's WebSocket).
 *
 * Hook for scripts and tests (window.pp3rss.live):
 *   connected (bool), frames (messages drawn; a message that arrives before the previous one
 *   was drawn replaces it), last (the last message drawn), state() (its
 *   state_name, or null), send(command) (as a button), onmessage (optional callback)
 */
(function () {
  "use strict";
  var api = window.pp3rss;
  var STATE_RGB = { "parked": "#5b6475", "starting": "#1f77b4", "running": "#2ca02c",
                    "fading": "#d68a00", "stopping": "#1f77b4", "e-stop": "#c0132a" };
  var footer = document.querySelector("footer");
  var panel = document.createElement("div");
  panel.id = "live";
  panel.style.cssText = "display:flex;align-items:center;gap:10px;flex:1";
  panel.innerHTML =
    "<span id=\"live-state\" style=\"font-weight:600;min-width:7ch;padding:2px 8px;" +
    "border-radius:4px;color:#fff;background:#5b6475\">&hellip;</span>" +
    "<button id=\"live-start\">start</button><button id=\"live-stop\">stop</button>" +
    "<button id=\"live-estop\" style=\"background:#c0132a;color:#fff;font-weight:600\">" +
    "E-STOP</button>" +
    "<span id=\"live-info\" style=\"font:12px ui-monospace,monospace;color:#5b6475\"></span>";
  footer.insertBefore(panel, footer.firstChild);
  var stateEl = document.getElementById("live-state"), info = document.getElementById("live-info");
  var meta = document.getElementById("meta");
  var baseMeta = meta.textContent;

  var live = { connected: false, frames: 0, last: null, onmessage: null, socket: null };
  live.state = function () { return live.last ? live.last.state_name : null; };
  live.send = function (command) {
    if (!live.socket || live.socket.readyState !== 1) return false;
    live.socket.send(JSON.stringify({ command: command }));
    return true;
  };
  api.live = live;
  document.getElementById("live-start").addEventListener("click", function () { live.send("start"); });
  document.getElementById("live-stop").addEventListener("click", function () { live.send("stop"); });
  document.getElementById("live-estop").addEventListener("click", function () { live.send("e-stop"); });
  document.addEventListener("keydown", function (e) {       // Escape: e-stop
    if (e.code === "Escape") live.send("e-stop");
  });

  function status(text) {
    meta.textContent = baseMeta + "  \u00b7  " + text;
  }
  function draw(m) {
    api.setPose(m.pose, m.theta);
    stateEl.textContent = m.state_name;
    stateEl.style.background = STATE_RGB[m.state_name] || "#5b6475";
    var c = m.counts || {};
    info.textContent = "t = " + m.t.toFixed(3) + " s  #" + m.seq +
      (m.flag_names.length ? "  [" + m.flag_names.join(", ") + "]" : "") +
      "  late " + c.late + "  refused " + c.refused + "  limited " + c.limited +
      "  violations " + c.violations + "  (" + m.shown + ")";
  }
  var pendingFrame = 0;
  function drawPending() {
    pendingFrame = 0;
    var m = live.pending;
    if (!m) return;
    live.pending = null;
    live.last = m;
    live.frames += 1;
    draw(m);
    if (live.onmessage) live.onmessage(m);
  }
  function connect() {
    var ws = new WebSocket("ws://" + location.host + "/ws");
    live.socket = ws;
    ws.onopen = function () { live.connected = true; status("live: connected to serve"); };
    ws.onmessage = function (ev) {          // drawn at the next animation frame: the newest
      live.pending = JSON.parse(ev.data);   // message only, never a queue of them
      if (!pendingFrame) pendingFrame = requestAnimationFrame(drawPending);
    };
    ws.onclose = function () {
      live.connected = false;
      stateEl.textContent = "no link";
      stateEl.style.background = "#8a8f99";
      status("live: not connected (serve stopped?), retrying");
      setTimeout(connect, 1000);
    };
  }
  connect();
})();
