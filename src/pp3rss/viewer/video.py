"""The viewer's scene drawn by matplotlib 3D (Agg): a picture (PNG) or a video (MP4, GIF).

The same scene as the page (:mod:`.scene`: points from :mod:`pp3rss.kinematics`, the XY table's
layout, body colours or margin colours), drawn with lines and polygons; beside the 3D view, the
actuator positions and forces over time with a cursor.  Frames are at k / fps from the first
sample, each showing the nearest sample (:func:`~pp3rss.viewer.scene.sample_at`), so a video
has floor(duration fps) + 1 frames.  Videos need the ``viewer`` extra (imageio and
imageio-ffmpeg, which bundles an ffmpeg binary; tqdm for the progress bar).
"""
from __future__ import annotations

import contextlib
import os
import tempfile
from pathlib import Path

import numpy as np

from ..errors import MissingExtraError, Pp3rssError
from ..progress import bar as progress_bar
from .scene import (BODY_RGB, VIOLATION_RGB, body_margins, frame_times, margin_rgb,
                    sample_at, scene_points)

AXIS_RGB = ("#d62728", "#2ca02c", "#1f4fd6")


def _box_faces(c0, c1):
    """The 6 faces (6, 4, 3) of the axis-aligned box with corners c0, c1."""
    x0, y0, z0 = c0
    x1, y1, z1 = c1
    v = np.array([[x0, y0, z0], [x1, y0, z0], [x1, y1, z0], [x0, y1, z0],
                  [x0, y0, z1], [x1, y0, z1], [x1, y1, z1], [x0, y1, z1]])
    idx = [[0, 1, 2, 3], [4, 5, 6, 7], [0, 1, 5, 4], [2, 3, 7, 6], [1, 2, 6, 5], [0, 3, 7, 4]]
    return v[idx]


class _Params:
    """The few robot numbers :func:`scene_points` needs, rebuilt from a scene dict."""

    def __init__(self, scene):
        bv = np.asarray(scene["bv"], dtype=float)
        self.a = scene["a"]
        self.b = float(np.linalg.norm(bv[0]))
        self._bv = bv

    @property
    def v_prime(self):
        return self._bv / self.b


class SceneArtist:
    """The scene's matplotlib artists on a 3D axes ``ax``; :meth:`update` shows sample k."""

    def __init__(self, ax, scene, lw=1.0):
        from mpl_toolkits.mplot3d.art3d import Poly3DCollection
        self.ax, self.scene, self.lw = ax, scene, lw
        # painter's order by layer (table under base under links under platform), not by
        # mplot3d's per-artist depth, which lets the long table bridge cover the links
        ax.computed_zorder = False
        self.p = _Params(scene)
        L = scene["layout"]
        self.L = L
        n = scene["t"].size
        self.margins = body_margins(scene["margins"], n) if scene["margins"] else {}
        P = scene_points(self.p, scene["pose"], scene["theta"])
        self.P = P
        s, rs = L["scale"], L["rail_size"]
        xr, yr = L["x_rail_range"], L["y_rail_range"]
        # fixed: X rails, ground outline, world axes
        for yy in L["x_rails_y"]:
            ax.plot(xr, [yy, yy], [L["z_x_rail"]] * 2, color=BODY_RGB["rail"], lw=4 * lw,
                    solid_capstyle="butt", zorder=1)
        bb = np.array(L["bbox"])
        gx = [bb[0, 0], bb[1, 0], bb[1, 0], bb[0, 0], bb[0, 0]]
        gy = [bb[0, 1], bb[0, 1], bb[1, 1], bb[1, 1], bb[0, 1]]
        ax.plot(gx, gy, [L["z_ground"]] * 5, color="0.75", lw=0.8 * lw, zorder=0)
        for j in range(3):
            e = np.zeros(3)
            e[j] = L["axes_length"]["world"]
            ax.plot([0, e[0]], [0, e[1]], [0, e[2]], color=AXIS_RGB[j], lw=2 * lw, zorder=9)
        # moving: X carriage (bridge + Y rails), Y carriage (plate), hub, housing, links
        self.x_carriage = Poly3DCollection([], facecolor=BODY_RGB["x_carriage"],
                                           edgecolor="0.3", linewidths=0.3 * lw, zorder=2)
        self.y_carriage = Poly3DCollection([], facecolor=BODY_RGB["y_carriage"],
                                           edgecolor="0.25", linewidths=0.3 * lw, zorder=4)
        ax.add_collection3d(self.x_carriage)
        ax.add_collection3d(self.y_carriage)
        self.y_rails = [ax.plot([], [], [], color=BODY_RGB["rail"], lw=3 * lw, zorder=3)[0]
                        for _ in range(2)]
        self.housing = ax.plot([], [], [], color=BODY_RGB["housing"], lw=9 * lw,
                               solid_capstyle="butt", zorder=5)[0]
        self.rod = ax.plot([], [], [], color=BODY_RGB["piston"], lw=5 * lw,
                           solid_capstyle="butt", zorder=5)[0]
        self.rotary = [ax.plot([], [], [], color=BODY_RGB["rotary_link"], lw=5 * lw,
                               solid_capstyle="butt", zorder=6)[0] for _ in range(3)]
        self.middle = [ax.plot([], [], [], color=BODY_RGB["middle_link"], lw=3 * lw,
                               zorder=7)[0]
                       for _ in range(3)]
        self.platform = Poly3DCollection([], facecolor=BODY_RGB["platform"], alpha=0.8,
                                         edgecolor="0.2", linewidths=0.5 * lw, zorder=8)
        ax.add_collection3d(self.platform)
        self.joints = ax.plot([], [], [], ls="none", marker="o", ms=4.5 * lw,
                              color=BODY_RGB["joint"], zorder=10)[0]
        self.frame = [ax.plot([], [], [], color=AXIS_RGB[j], lw=2 * lw, zorder=11)[0]
                      for j in range(3)]
        ax.set_xlim(bb[0, 0], bb[1, 0])
        ax.set_ylim(bb[0, 1], bb[1, 1])
        ax.set_zlim(bb[0, 2], bb[1, 2])
        ax.set_box_aspect(np.ptp(bb, axis=0))
        ax.set_xlabel("x [m]")
        ax.set_ylabel("y [m]")
        ax.set_zlabel("z [m]")
        ax.view_init(elev=24, azim=-57)
        self.xc_faces = _box_faces(
            (-L["x_carriage"]["dx"] / 2, yr[0], L["x_carriage"]["z"][0]),
            (L["x_carriage"]["dx"] / 2, yr[1], L["x_carriage"]["z"][1]))
        yc = L["y_carriage"]
        self.yc_faces = _box_faces((-yc["dx"] / 2, -yc["dy"] / 2, yc["z"][0]),
                                   (yc["dx"] / 2, yc["dy"] / 2, yc["z"][1]))
        self.s, self.rs = s, rs

    def colours(self, k):
        """{body: RGB} shown at sample k (margin colours where margins are given)."""
        out = {}
        for body in ("x_carriage", "y_carriage", "piston", "rotary_link_1", "rotary_link_2",
                     "rotary_link_3", "middle_link_1", "middle_link_2", "middle_link_3",
                     "platform"):
            if body in self.margins:
                out[body] = tuple(margin_rgb(self.margins[body][k]))
            else:
                out[body] = BODY_RGB[body.rstrip("_123") if body[-1].isdigit() else body]
        return out

    def update(self, k):
        P, L = self.P, self.L
        pt = {name: P[name][k] for name in P}
        x, y = pt["M"][0], pt["M"][1]
        self.x_carriage.set_verts(self.xc_faces + np.array([x, 0.0, 0.0]))
        self.y_carriage.set_verts(self.yc_faces + np.array([x, y, 0.0]))
        yr = L["y_rail_range"]
        for r, sg in zip(self.y_rails, (-1, 1)):
            xx = x + sg * L["y_rail_dx"]
            r.set_data_3d([xx, xx], yr, [L["z_y_rail"]] * 2)
        B, M = pt["B"], pt["M"]
        self.housing.set_data_3d([x, x], [y, y], [L["hub"]["z"][0], L["housing"]["z_top"]])
        self.rod.set_data_3d([x, x], [y, y], [0.0, M[2]])
        for i in range(3):
            A, Bi = pt[f"A{i + 1}"], pt[f"B{i + 1}"]
            self.rotary[i].set_data_3d([B[0], A[0]], [B[1], A[1]], [B[2], A[2]])
            self.middle[i].set_data_3d([A[0], Bi[0]], [A[1], Bi[1]], [A[2], Bi[2]])
        tri = np.array([pt["B1"], pt["B2"], pt["B3"]])
        self.platform.set_verts([tri])
        J = np.array([pt[n] for n in ("A1", "A2", "A3", "B1", "B2", "B3", "M")])
        self.joints.set_data_3d(J[:, 0], J[:, 1], J[:, 2])
        from ..rotation import rotation_matrix
        R = rotation_matrix(self.scene["pose"][k, 3:6])
        ln = L["axes_length"]["platform"]
        for j in range(3):
            e = M + ln * R[:, j]
            self.frame[j].set_data_3d([M[0], e[0]], [M[1], e[1]], [M[2], e[2]])
        c = self.colours(k)
        self.x_carriage.set_facecolor(c["x_carriage"])
        self.y_carriage.set_facecolor(c["y_carriage"])
        self.rod.set_color(c["piston"])
        for i in range(3):
            self.rotary[i].set_color(c[f"rotary_link_{i + 1}"])
            self.middle[i].set_color(c[f"middle_link_{i + 1}"])
        self.platform.set_facecolor(c["platform"] + (0.8,))


class PlotsArtist:
    """Actuator positions and forces over time (4 panels) with a cursor at the shown sample."""

    def __init__(self, axes, scene, lw=1.0):
        t = scene["t"] - scene["t"][0]
        pose, theta, Q = scene["pose"], scene["theta"], scene["Q"]
        panels = [("prismatic actuators [m]", [pose[:, j] for j in range(3)],
                   ["q_x", "q_y", "q_z"]),
                  ("rotary actuators [rad]", [theta[:, j] for j in range(3)],
                   ["theta1", "theta2", "theta3"]),
                  ("forces [N]", [Q[:, j] for j in range(3)], ["F_x", "F_y", "F_z"]),
                  ("torques [N m]", [Q[:, 3 + j] for j in range(3)], ["tau1", "tau2", "tau3"])]
        styles = [dict(ls="-", lw=2.4 * lw), dict(ls="--", lw=1.7 * lw), dict(ls=":", lw=1.7 * lw)]
        marks = sorted({s for v in scene["violations"] for s in v["samples"]})
        self.cursors = []
        for ax, (title, series, names) in zip(axes, panels):
            for ys, name, st in zip(series, names, styles):
                ax.plot(t, ys, label=name, **st)
            ax.set_title(title, fontsize=9, loc="left")
            ax.grid(True, alpha=0.3)
            ax.tick_params(labelsize=7)
            ax.legend(fontsize=7, loc="upper right", ncol=3, frameon=False)
            if marks:
                ax.plot(t[marks], np.full(len(marks), 0.0), transform=ax.get_xaxis_transform(),
                        ls="none", marker="|", ms=8, color=VIOLATION_RGB)
            self.cursors.append(ax.axvline(0.0, color="k", lw=0.8 * lw))
        for ax in axes[:-1]:
            ax.tick_params(labelbottom=False)
        axes[-1].set_xlabel("time t [s]", fontsize=8)
        self.t = t

    def update(self, k):
        for c in self.cursors:
            c.set_xdata([self.t[k], self.t[k]])


def _figure(scene, size, plots):
    import matplotlib
    matplotlib.use("Agg")
    from matplotlib.figure import Figure
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    w, h = size
    dpi = 100
    fig = Figure(figsize=(w / dpi, h / dpi), dpi=dpi)
    FigureCanvasAgg(fig)
    lw = max(0.5, min(w, h) / 720)
    if plots:
        # matplotlib's constrained layout, computed once on the first frame (the caption's
        # longest form) and then frozen: no title, label or tick label overlaps another at
        # any size (at 640x360 the fixed margins put the panels' titles on the tick labels
        # above them); the time axis is labelled on the bottom panel only
        fig.set_layout_engine("constrained", h_pad=2 / dpi, w_pad=2 / dpi, hspace=0.0,
                              wspace=0.06)
        gs = fig.add_gridspec(4, 2, width_ratios=(1.45, 1))
        ax3 = fig.add_subplot(gs[:, 0], projection="3d")
        axp = [fig.add_subplot(gs[j, 1]) for j in range(4)]
        for a in axp[1:]:
            a.sharex(axp[0])
        plots_artist = PlotsArtist(axp, scene, lw=lw)
    else:
        ax3 = fig.add_axes((0, 0, 1, 0.94), projection="3d")
        plots_artist = None
    scene_artist = SceneArtist(ax3, scene, lw=lw)
    title = fig.suptitle("", fontsize=10, x=0.01, ha="left")
    if plots:
        import warnings
        scene_artist.update(0)
        title.set_text(_caption(scene, scene["t"].size - 1))
        with warnings.catch_warnings():     # a frame too small for any layout keeps the grid's
            warnings.filterwarnings("ignore", "constrained_layout not applied", UserWarning)
            fig.canvas.draw()
        fig.set_layout_engine("none")
    return fig, scene_artist, plots_artist, title


def _frame_rgb(fig, size):
    fig.canvas.draw()
    img = np.asarray(fig.canvas.buffer_rgba())[..., :3]
    w, h = size
    if img.shape[:2] != (h, w):                   # float rounding of figsize * dpi
        out = np.full((h, w, 3), 255, dtype=np.uint8)
        hh, ww = min(h, img.shape[0]), min(w, img.shape[1])
        out[:hh, :ww] = img[:hh, :ww]
        img = out
    return np.ascontiguousarray(img)


def _caption(scene, k):
    t = scene["t"][k] - scene["t"][0]
    return f"{scene['title']}    t = {t:.3f} s (sample {k})"


def write_picture(scene, path, sample=0, size=(1000, 800), plots=False):
    """Sample ``sample`` of the scene as a PNG of ``size`` (width, height) [pixels], written
    atomically; ``plots`` adds the actuator panels.  Needs only matplotlib."""
    from ..io import atomic_write
    fig, sa, pa, title = _figure(scene, size, plots)
    sa.update(sample)
    if pa:
        pa.update(sample)
    title.set_text(scene["title"])
    with atomic_write(path, "wb") as fh:
        fig.savefig(fh, format="png", dpi=100)
    return {"path": str(path)}


def check_video_options(fmt, fps, size):
    """Refuse bad video options before any work: fps in (0, 240], size (w, h) >= 64 pixels,
    even for MP4 (H.264 with 4:2:0 colour)."""
    if not (np.isfinite(fps) and 0 < fps <= 240):
        raise Pp3rssError(f"--fps must be a frame rate in (0, 240] per second, got {fps!r}")
    w, h = size
    if not (int(w) == w and int(h) == h and w >= 64 and h >= 64 and w * h <= 4096 * 4096):
        raise Pp3rssError(f"--size must be WIDTHxHEIGHT in pixels, each at least 64, got "
                          f"{w}x{h}")
    if fmt == ".mp4" and (w % 2 or h % 2):
        raise Pp3rssError(f"--size {w}x{h}: width and height must be even for MP4 (H.264)")


def _imageio(fmt):
    try:
        import imageio
        if fmt == ".mp4":
            import imageio_ffmpeg  # noqa: F401  (the ffmpeg binary)
    except ImportError:
        raise MissingExtraError("videos need imageio and imageio-ffmpeg: "
                                "pip install 'pp3rss[viewer]'") from None
    return imageio


class _GifWriter:
    """Frames to a GIF through imageio's Pillow plugin (delays in 1/100 s: ``delay_ms`` is
    rounded to 10 ms)."""

    def __init__(self, imageio, path, delay_ms):
        import imageio.v3 as iio3
        self.f = iio3.imopen(path, "w", plugin="pillow", extension=".gif")
        self.delay = delay_ms

    def append_data(self, frame):
        self.f.write(frame, duration=self.delay, loop=0)

    def close(self):
        self.f.close()


def write_video(scene, path, fps=30.0, size=(1280, 720), progress=True):
    """The scene as a video at ``path`` (.mp4: H.264 by the ffmpeg that imageio-ffmpeg
    bundles; .gif: Pillow, frame delays in 1/100 s so fps is rounded to that).

    Frame k shows the sample nearest to k / fps [s from the first sample]; floor(duration fps)
    + 1 frames.  ``size`` (width, height) [pixels].  A progress bar on stderr (tqdm) when
    ``progress``.  Written to a temporary file next to ``path`` that replaces it only when
    complete.  Returns {"frames": n, "fps": fps, "bytes": size of the file}.
    """
    path = Path(path)
    fmt = path.suffix.lower()
    if fmt not in (".mp4", ".gif"):
        raise Pp3rssError(f"{path}: a video is .mp4 or .gif")
    check_video_options(fmt, fps, size)
    imageio = _imageio(fmt)
    from ..io import check_writable, current_umask
    check_writable(path)
    times = frame_times(scene["t"][-1] - scene["t"][0], fps)
    samples = sample_at(scene["t"], times)
    fig, sa, pa, title = _figure(scene, size, plots=True)
    try:
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=fmt, dir=path.parent)
        os.close(fd)
    except OSError as exc:
        raise Pp3rssError(f"{path}: cannot write ({exc.strerror})") from None
    try:
        if fmt == ".mp4":
            writer = imageio.v2.get_writer(tmp, format="FFMPEG", mode="I", fps=fps,
                                           codec="libx264", pixelformat="yuv420p",
                                           macro_block_size=1, quality=7,
                                           ffmpeg_log_level="error")
        else:
            writer = _GifWriter(imageio, tmp, max(10, round(100.0 / fps) * 10))
        bar = progress_bar(len(samples), path.name, "frame", enabled=progress, leave=True)
        with contextlib.closing(writer):
            for k in samples:
                sa.update(int(k))
                pa.update(int(k))
                title.set_text(_caption(scene, int(k)))
                writer.append_data(_frame_rgb(fig, size))
                bar.update(1)
        bar.close()
        os.chmod(tmp, 0o666 & ~current_umask())
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise
    return {"frames": int(len(samples)), "fps": float(fps), "bytes": path.stat().st_size}


