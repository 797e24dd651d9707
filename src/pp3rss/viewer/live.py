"""The live page of ``pp3rss serve --view PORT``: the viewer with the robot as serve drives it.

:class:`LiveView` serves, on one TCP port, the viewer's page (``GET /``: the offline page of
:mod:`pp3rss.viewer.page` with ``live.js``, every script inlined, nothing fetched) and a
WebSocket (``/ws``) that streams the newest state of the loop as JSON at ``rate`` Hz (default
30) and takes the page's buttons (start, stop, e-stop) back.

It never slows the loop: it runs in its own thread (an asyncio event loop of the ``websockets``
package, the ``serve`` extra) and only *samples* the loop: each frame it copies the last
set-point datagram the loop built (:attr:`pp3rss.serve.loop.Server.buf`, 268 bytes, decoded
and its CRC checked: a copy taken while the loop was writing it is taken again) and, with a
simulated rig, the plant's newest pose and q; the loop does nothing for it.  A button's command
goes into :meth:`pp3rss.serve.loop.Server.post`, which the loop reads at its next tick as it
reads a control datagram.  Shown: the simulated rig (``--plant``) if there is one, else the
set-points.
"""
from __future__ import annotations

import json
import threading
import time

import numpy as np

from ..errors import Pp3rssError

#: frames per second of the stream (the page draws each as it comes)
RATE = 30.0

FLAG_NAMES = ((1, "limited"), (2, "stale"), (4, "refused"), (8, "late"))


def require_websockets():
    """The parts of ``websockets`` the page uses; one clear error without the extra."""
    try:
        import websockets  # noqa: F401
        from websockets.asyncio.server import broadcast, serve
        from websockets.datastructures import Headers
        from websockets.http11 import Response
    except ImportError:
        raise Pp3rssError("--view needs the websockets package: pip install 'pp3rss[serve]'") \
            from None
    return serve, broadcast, Headers, Response


def live_page(robot, park):
    """The live page (str) for ``robot``, showing ``park`` (6,) until the first frame; the XY
    table's rails span the strokes of q_x and q_y."""
    from ..trajectory import Motion
    from .data import scene_data
    from .page import page_html
    from .scene import scene_layout
    park = np.asarray(park, dtype=float)
    z = np.zeros((1, 6))
    scene = scene_data(robot, Motion(np.zeros(1), park[None], z, z, name="live"), margins={},
                       title=f"pp3rss serve: {robot.params.source}")
    corners = np.repeat(park[None], 4, axis=0)
    L = robot.params.limits
    for j in range(3):
        rec = L.actuator(j)
        if rec is not None and rec["stroke"] is not None:
            corners[0, j], corners[1, j] = rec["stroke"]
    scene["layout"] = scene_layout(robot.params, corners)
    return page_html(scene, live=True)


def snapshot(server):
    """The newest state of ``server`` as the page's JSON message (dict), or None before the
    first tick.  Reads the loop's last datagram (taken again if the copy was torn) and the
    plant's newest pose and q; never blocks the loop."""
    from ..serve import protocol as P
    if server.seq == 0:
        return None
    for _ in range(5):
        data = bytes(server.buf)
        try:
            d = P.decode_setpoint(data)
            break
        except P.ProtocolError:
            time.sleep(1e-4)                   # the loop was writing it
    else:
        return None
    pose, theta, shown = d["pose"], d["q"][3:6], "set-points"
    plant = getattr(server, "plant_view", None)
    if plant is not None:
        pp, pq = plant
        if np.all(np.isfinite(pp)) and np.all(np.isfinite(pq)):
            pose, theta, shown = pp, pq[3:6], "plant"
    n = server.n
    tel = server.tel.n
    return {"seq": d["seq"], "t": d["t"], "state": d["state"],
            "state_name": P.STATES[d["state"]], "flags": d["flags"],
            "flag_names": [name for bit, name in FLAG_NAMES if d["flags"] & bit],
            "pose": pose.tolist(), "theta": theta.tolist(), "shown": shown,
            "setpoint_pose": d["pose"].tolist(), "q": d["q"].tolist(),
            "counts": {"ticks": n["ticks"], "late": n["late"], "limited": n["limited"],
                       "violations": n["violations"], "page_commands": n["page"],
                       "refused": tel["malformed"] + tel["implausible"],
                       "accepted": tel["accepted"]}}


class LiveView:
    """The page and its WebSocket on host:port (port 0: any free port; :attr:`address` the
    bound one) for the running :class:`~pp3rss.serve.loop.Server` ``server``; ``rate`` frames
    per second.  :meth:`close` stops it.  A port that cannot be bound is a
    :class:`~pp3rss.errors.Pp3rssError` naming it."""

    def __init__(self, server, host="127.0.0.1", port=0, rate=RATE, option="--view"):
        self._serve, self._broadcast, Headers, Response = require_websockets()
        self.server = server
        self.rate = float(rate)
        body = live_page(server.robot, server.park).encode("utf-8")
        self._page = Response(200, "OK", Headers([("Content-Type", "text/html; charset=utf-8"),
                                                  ("Content-Length", str(len(body))),
                                                  ("Cache-Control", "no-store")]), body)
        self._nf = Response(404, "Not Found", Headers([("Content-Type", "text/plain"),
                                                       ("Content-Length", "10")]), b"not found\n")
        self.clients = set()
        self.frames = 0
        self.commands = 0
        self.refused = 0
        self.address = None
        self._error = None
        self._ready = threading.Event()
        self._loop = None
        self._stop = None
        self.thread = threading.Thread(target=self._thread, args=(host, int(port)),
                                       name="pp3rss-serve-view", daemon=True)
        self.thread.start()
        self._ready.wait(30.0)
        if self._error is not None or self.address is None:
            self.thread.join(5.0)
            why = self._error or "did not start within 30 s"
            raise Pp3rssError(f"{option} {host}:{port}: cannot listen on TCP ({why})")

    @property
    def url(self):
        return f"http://{self.address[0]}:{self.address[1]}/"

    # --- the thread ------------------------------------------------------------------------------

    def _thread(self, host, port):
        import asyncio
        try:
            asyncio.run(self._main(host, port))
        except OSError as exc:
            self._error = exc.strerror or str(exc)
        except Exception as exc:                          # noqa: BLE001 - said at start-up
            self._error = f"{type(exc).__name__}: {exc}"
        finally:
            self._ready.set()

    async def _main(self, host, port):
        import asyncio
        self._loop = asyncio.get_running_loop()
        self._stop = self._loop.create_future()
        async with self._serve(self._handler, host, port, process_request=self._http,
                               max_size=4096, ping_interval=None) as ws_server:
            sock = next(iter(ws_server.sockets))
            self.address = sock.getsockname()[:2]
            self._ready.set()
            period = 1.0 / self.rate
            last_seq = None
            while not self._stop.done():
                await asyncio.wait([self._stop], timeout=period)
                if not self.clients:
                    continue
                msg = snapshot(self.server)
                if msg is None or msg["seq"] == last_seq:
                    continue
                last_seq = msg["seq"]
                self._broadcast(self.clients, json.dumps(msg, separators=(",", ":")))
                self.frames += 1

    def _http(self, connection, request):
        if request.path == "/ws":
            return None                                   # the WebSocket handshake
        if request.path in ("/", "/index.html"):
            return self._page
        return self._nf

    async def _handler(self, ws):
        from ..serve import protocol as P
        names = {v: k for k, v in P.COMMANDS.items()}
        self.clients.add(ws)
        try:
            msg = snapshot(self.server)
            if msg is not None:
                await ws.send(json.dumps(msg, separators=(",", ":")))
            async for text in ws:
                try:
                    cmd = names[json.loads(text)["command"]]
                except (ValueError, KeyError, TypeError):
                    self.refused += 1
                    continue
                self.commands += 1
                self.server.post(cmd)
        except Exception:                                 # noqa: BLE001 - a client went away
            pass
        finally:
            self.clients.discard(ws)

    def close(self):
        """Stop serving (the clients are disconnected) and join the thread."""
        if self._loop is not None and self._stop is not None:
            try:
                self._loop.call_soon_threadsafe(
                    lambda: self._stop.done() or self._stop.set_result(None))
            except RuntimeError:
                pass                                      # the loop has ended already
        self.thread.join(10.0)

    def stats(self):
        return {"url": self.url, "frames": self.frames, "commands": self.commands,
                "refused": self.refused}
