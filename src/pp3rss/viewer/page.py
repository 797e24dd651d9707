"""The self-contained HTML page of the viewer: template + three.js + viewer.js + the scene.

Nothing on the page is fetched: the scripts (three.js, its OrbitControls, viewer.js) and the
scene's data are inlined, and a Content-Security-Policy (``default-src 'none'``) makes any
attempt to load something else fail loudly in the browser's console.
"""
from __future__ import annotations

import html
import re
from importlib import resources

from .data import scene_json

#: three.js release of the vendored build (vendor/three.min.js, vendor/OrbitControls.js).
THREE_VERSION = "147"

_SLOT = re.compile(r"@@([A-Z_]+)@@")


def _resource(name):
    return resources.files("pp3rss.viewer").joinpath(name).read_text(encoding="utf-8")


def _script(text):
    """Script text safe inside ``<script>``: a literal ``</script`` would end the element."""
    return re.sub(r"</(script)", r"<\\/\1", text, flags=re.IGNORECASE)


def page_html(scene, live=False):
    """The page (str) for a scene of :func:`~pp3rss.viewer.data.scene_data`; ``live``: the live
    page of ``pp3rss serve --view`` (:mod:`pp3rss.viewer.live`): live.js after viewer.js, and
    the Content-Security-Policy lets the page connect to the origin it came from (its
    WebSocket), nothing else."""
    from .. import __version__
    slots = {
        "CONNECT": "; connect-src 'self'" if live else "",
        "LIVE": f"<script>\n{_script(_resource('live.js'))}\n</script>\n" if live else "",
        "TITLE": html.escape(scene["title"]),
        "VERSION": __version__,
        "THREE": THREE_VERSION,
        "DATA": scene_json(scene),
        "THREE_JS": _script(_resource("vendor/three.min.js")),
        "ORBIT_JS": _script(_resource("vendor/OrbitControls.js")),
        "VIEWER_JS": _script(_resource("viewer.js")),
    }
    # one pass over the template only: slot markers inside the inlined scripts stay as they are
    return _SLOT.sub(lambda m: slots[m.group(1)], _resource("page.html"))


def write_page(scene, path):
    """Write the page of ``scene`` to ``path`` atomically (UTF-8); returns its size [bytes]."""
    from ..io import atomic_write
    data = page_html(scene).encode("utf-8")
    with atomic_write(path, "wb") as fh:
        fh.write(data)
    return len(data)
