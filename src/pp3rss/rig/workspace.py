"""The workspace of the parallel part (``pp3rss workspace``): the admissible set in
(z, roll, pitch) at x = y = home, yaw = 0.

By the coaxial actuators yaw is an exact symmetry (turning the whole parallel part about the
vertical axis through B changes no margin of :mod:`pp3rss.admissibility`), and x, y only move
the XY table, so the parallel robot's workspace is three-dimensional: (z, roll, pitch), its
volume in m rad^2.

Box.  z from the piston's stroke if the file gives one, else from 0 to l + b (M above the base
plane, on the side of home; beyond l + b no leg closes); roll in [-pi, pi], pitch in
[-pi/2, pi/2].  A coarse pass (16 x 48 x 24 poses) finds the admissible part; the fine grid spans
its bounding box widened by one coarse cell (clipped to the box).

Volume.  On the fine grid (n_z x n_roll x n_pitch nodes), g = the smallest normalised margin
(>= 0 iff admissible).  Along each pitch line the admissible length is exact between nodes of
one sign and, where g changes sign, the crossing is placed by linear interpolation of g (error
O(h^2) for a smooth boundary); the lengths are integrated over roll and z by the trapezoidal
rule.  The default resolution (:data:`RESOLUTION`) meets 1 % (the convergence under refinement is
in the tests and ``make bench``).  A singularity's tolerance slab thinner than the grid step is
not resolved; its volume is of the order of the tolerance and it is drawn as a locus.

Dimensionally homogeneous Jacobian.  The parallel part maps [q_z-dot, theta-dot] to
[z-dot, Omega] (eqs. 9-11, J restricted to those rows and columns).  Scaling the angular rates by
a characteristic length on each side, the platform radius b for Omega (the speed of the platform
joints B_i) and the rotary link length a for theta-dot (the speed of A_i), gives

    [z-dot, b Omega] = J_h [q_z-dot, a theta-dot],
    J_h = diag(1, b, b, b) J_p diag(1, 1/a, 1/a, 1/a)

with every entry dimensionless; its condition number (1 at isotropy, inf at a singularity)
colours the slices.

Maximum tilt per height.  From the level platform at height z, rays (roll, pitch) = s (cos phi,
sin phi), phi in ``directions`` directions, scanned as the envelope's excursions
(:func:`pp3rss.rig.paths.first_exits`); tilt = angle(R e3, e3) at the first inadmissible pose.
``max_tilt`` is the largest over directions, ``tilt_all_directions`` the smallest (the platform
can tilt that far whichever way), each with its binding limit.

Singularity loci.  Zeros of the signed measures det(W) / b^3 (type II) and n_i . (e3 x u_i)
(type I, leg i) on the fine grid (sign changes along pitch between reachable nodes, placed by
linear interpolation).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..admissibility import admissible, worst_margins
from ..errors import Pp3rssError
from ..progress import bar as progress_bar
from .paths import first_exits

#: default fine-grid nodes (z, roll, pitch) of :func:`workspace`
RESOLUTION = (48, 96, 96)
COARSE = (16, 48, 24)
LOCUS_KINDS = ("type II", "type I leg 1", "type I leg 2", "type I leg 3")


@dataclass
class Workspace:
    """The workspace of a robot (module doc).

    volume [m rad^2]; box {"z", "roll", "pitch"}: the fine grid's ranges [m, rad];
    resolution (n_z, n_roll, n_pitch); names: the constraint columns; grid: {"z", "roll",
    "pitch" (1-D node arrays), "worst" (n_z, n_roll, n_pitch) smallest normalised margin,
    "binding" (same) column index}; tilt: {"z" (n_h,), "max_tilt", "tilt_all_directions"
    (n_h,) [rad, NaN where the level pose is inadmissible], "binding_max",
    "binding_all" (lists of (limit, item) or None)}; slices: list of {"z", "roll", "pitch",
    "worst", "binding", "cond", "type2", "type1"}; loci (k, 4): z, roll, pitch, kind (index of
    :data:`LOCUS_KINDS`); characteristic_length {"platform": b, "actuator": a} [m].
    """

    volume: float
    box: dict
    resolution: tuple
    names: tuple
    grid: dict
    tilt: dict
    slices: list
    loci: np.ndarray
    characteristic_length: dict
    robot: str = ""
    wall_time: float = 0.0
    files: list = field(default_factory=list)

    def loci_summary(self):
        """{kind: {"points": n, "in_workspace": m}}: locus points found, and those between two
        admissible nodes (a singular surface through the admissible set)."""
        out = {}
        for k, kind in enumerate(LOCUS_KINDS):
            sel = self.loci[:, 3] == k
            out[kind] = {"points": int(sel.sum()),
                         "in_workspace": int(self._inside[sel].sum()) if sel.any() else 0}
        return out

    _inside: np.ndarray = field(default=None, repr=False)

    def to_dict(self):
        """JSON form: volume, box, resolution, characteristic lengths, max tilt per height,
        singularity loci summary, slice heights."""
        def b(name):
            return None if name is None else {"limit": name[0], "item": name[1]}

        def num(x):
            return None if not np.isfinite(x) else float(x)
        return {
            "volume": float(self.volume), "unit": "m rad^2",
            "box": {k: [float(v[0]), float(v[1])] for k, v in self.box.items()},
            "resolution": list(self.resolution),
            "characteristic_length": self.characteristic_length,
            "max_tilt": [{"z": float(z), "max_tilt": num(a), "binding_max": b(ba),
                          "tilt_all_directions": num(m), "binding_all": b(bm)}
                         for z, a, ba, m, bm in zip(self.tilt["z"], self.tilt["max_tilt"],
                                                    self.tilt["binding_max"],
                                                    self.tilt["tilt_all_directions"],
                                                    self.tilt["binding_all"])],
            "singularity_loci": self.loci_summary(),
            "slices": [float(s["z"]) for s in self.slices],
            "files": list(self.files),
        }

    def summary(self):
        """A few readable lines."""
        zs = self.tilt["z"]
        lines = [f"workspace of the parallel part, robot: {self.robot}",
                 f"volume {self.volume:.6g} m rad^2 over z in [{self.box['z'][0]:.4g}, "
                 f"{self.box['z'][1]:.4g}] m (grid {self.resolution[0]} x {self.resolution[1]} "
                 f"x {self.resolution[2]}, {self.wall_time:.1f} s)",
                 f"{'z [m]':>8s}  {'max tilt [deg]':>14s}  {'bound by':24s}  "
                 f"{'every direction [deg]':>21s}  bound by"]
        step = max(1, len(zs) // 8)
        for k in list(range(0, len(zs), step)) + ([len(zs) - 1] if (len(zs) - 1) % step else []):
            a, m = self.tilt["max_tilt"][k], self.tilt["tilt_all_directions"][k]
            ba, bm = self.tilt["binding_max"][k], self.tilt["binding_all"][k]
            lines.append(f"{zs[k]:8.4f}  {np.degrees(a):14.2f}  "
                         f"{(' '.join(ba) if ba else '-'):24s}  {np.degrees(m):21.2f}  "
                         f"{' '.join(bm) if bm else '-'}")
        for kind, v in self.loci_summary().items():
            lines.append(f"singularity locus {kind}: {v['points']} grid points "
                         f"({v['in_workspace']} inside the admissible set)")
        return "\n".join(lines)


def _poses(p, z, roll, pitch):
    """Poses (..., 6) at x = y = home, yaw = 0 from broadcastable z, roll, pitch."""
    z, roll, pitch = np.broadcast_arrays(z, roll, pitch)
    pose = np.zeros(z.shape + (6,))
    pose[..., 0], pose[..., 1] = p.home[0], p.home[1]
    pose[..., 2], pose[..., 3], pose[..., 4] = z, roll, pitch
    return pose


def z_box(p):
    """The workspace's z range [m]: the piston's stroke, else 0 .. l + b on the side of home."""
    st = p.limits.q_z.stroke
    if st is not None:
        return float(st[0]), float(st[1])
    top = p.l + p.b
    return (0.0, top) if p.home[2] > 0 else (-top, 0.0)


def _bounding_box(p, tol):
    """Bounding box (z, roll, pitch ranges) of the admissible nodes of a coarse grid, widened
    by one coarse cell and clipped to the full box."""
    z0, z1 = z_box(p)
    full = ((z0, z1), (-np.pi, np.pi), (-np.pi / 2, np.pi / 2))
    axes = [np.linspace(lo, hi, n) for (lo, hi), n in zip(full, COARSE)]
    Z, Rr, Pp = np.meshgrid(*axes, indexing="ij")
    ok = admissible(p, _poses(p, Z, Rr, Pp), tol=tol)
    home = np.array([p.home[2], 0.0, 0.0])
    out = []
    for k, ax in enumerate(axes):
        other = tuple(i for i in range(3) if i != k)
        idx = np.flatnonzero(ok.any(axis=other))
        h = ax[1] - ax[0]
        if idx.size == 0:              # a workspace smaller than the coarse grid: about home
            lo, hi = home[k] - h, home[k] + h
        else:
            lo = min(ax[idx[0]] - h, home[k] - h)
            hi = max(ax[idx[-1]] + h, home[k] + h)
        out.append((max(lo, full[k][0]), min(hi, full[k][1])))
    return out


def _line_lengths(g, h):
    """Admissible length along the last axis of g (>= 0 inside) with nodes h apart: exact
    between nodes of one sign, linear interpolation of g at a sign change."""
    ga, gb = g[..., :-1], g[..., 1:]
    inside_a, inside_b = ga >= 0, gb >= 0
    with np.errstate(divide="ignore", invalid="ignore"):
        frac = np.where(inside_a & inside_b, 1.0,
                        np.where(inside_a == inside_b, 0.0,
                                 np.where(inside_a, ga, gb) / (np.abs(ga) + np.abs(gb))))
    return frac.sum(axis=-1) * h


def _zeros_along(f, valid, axis_vals):
    """Interpolated zeros of f along its last axis between valid neighbours: (indices of the
    leading axes (k, ndim-1), position along the last axis (k,))."""
    fa, fb = f[..., :-1], f[..., 1:]
    ok = valid[..., :-1] & valid[..., 1:] & (np.sign(fa) * np.sign(fb) < 0)
    idx = np.argwhere(ok)
    if idx.size == 0:
        return idx[:, :-1], np.zeros(0), idx
    a = fa[ok]
    b = fb[ok]
    x0 = axis_vals[idx[:, -1]]
    x1 = axis_vals[idx[:, -1] + 1]
    return idx[:, :-1], x0 + (x1 - x0) * a / (a - b), idx


def homogeneous_condition(p, pose, q, backend="auto"):
    """Condition number (...) of the dimensionally homogeneous Jacobian J_h (module doc) at
    non-singular poses (..., 6) with joint coordinates q (..., 6): compiled
    (:func:`pp3rss.fast.conditioning.homogeneous_condition`, to round-off of this numpy
    code: J from :func:`pp3rss.kinematics.jacobian`, numpy's SVD) where numba is present."""
    from ..backend import backend_module
    fast = backend_module(backend)
    pose, q = np.broadcast_arrays(np.asarray(pose, dtype=float), np.asarray(q, dtype=float))
    if fast is not None:
        return fast.homogeneous_condition(p, pose, q[..., 3:6]).reshape(pose.shape[:-1])
    from ..kinematics import jacobian
    J = jacobian(p, pose, q)[0][..., 2:6, 2:6]
    Jh = J * np.array([1.0, p.b, p.b, p.b])[:, None] / np.array([1.0, p.a, p.a, p.a])[None, :]
    sv = np.linalg.svd(Jh, compute_uv=False)
    return sv[..., 0] / sv[..., -1]


def workspace(robot, resolution=None, slices=6, slice_resolution=121, heights=25,
              directions=48, tilt_step=5e-3, progress=True) -> Workspace:
    """The workspace of the parallel part of ``robot`` (module doc).

    resolution : (n_z, n_roll, n_pitch) fine-grid nodes or one int for all three (default
    :data:`RESOLUTION`); slices : number of roll-pitch slices (heights evenly inside the z
    range), each slice_resolution^2 poses; heights, directions : the max-tilt rays; tilt_step
    [rad] : their scan step; progress : a tqdm bar on stderr.
    """
    import time
    from .envelope import check_home_admissible
    t_start = time.perf_counter()
    p, tol = robot.params, robot.singularity_tol
    check_home_admissible(robot)
    res = RESOLUTION if resolution is None else (
        (int(resolution),) * 3 if np.ndim(resolution) == 0 else tuple(int(r) for r in resolution))
    if min(res) < 3:
        raise Pp3rssError(f"workspace resolution must be at least 3 nodes per axis, got {res}")
    (z0, z1), (r0, r1), (q0, q1) = _bounding_box(p, tol)
    zs, rs, ps = (np.linspace(a, b, n) for (a, b), n in zip(((z0, z1), (r0, r1), (q0, q1)), res))
    hp = ps[1] - ps[0]
    bar = progress_bar(res[0] + heights, "workspace", "z", enabled=progress)
    # the fine grid in one call of the reduced predicate (no (..., K) arrays), z fastest (the
    # poses of one (roll, pitch) share R, the kernel's libm part), then back to (z, roll, pitch)
    g = worst_margins(p, _poses(p, zs[None, None, :], rs[:, None, None], ps[None, :, None]),
                      tol=tol)
    names = g["names"]
    worst, binding, adm, reach, type1, type2 = (
        np.ascontiguousarray(np.moveaxis(g[k], 2, 0))
        for k in ("worst", "binding", "admissible", "reachable", "type1", "type2"))
    fields = [(type2, reach.all(axis=-1))] + [(type1[..., i], reach[..., i]) for i in range(3)]
    zk_, kinds, loci, inside = [], [], [], []
    for kind, (f, valid) in enumerate(fields):
        lead, x, idx = _zeros_along(f, valid, ps)
        if x.size:
            zk_.append(lead[:, 0])
            kinds.append(np.full(x.size, kind))
            loci.append(np.column_stack([zs[lead[:, 0]], rs[lead[:, 1]], x,
                                         np.full(x.size, kind)]))
            inside.append(adm[idx[:, 0], idx[:, 1], idx[:, 2]]
                          & adm[idx[:, 0], idx[:, 1], idx[:, 2] + 1])
    if loci:                            # rows by height, then kind (as z by z, kind by kind)
        order = np.argsort(np.concatenate(zk_) * len(fields) + np.concatenate(kinds),
                           kind="stable")
        loci = [np.concatenate(loci)[order]]
        inside = [np.concatenate(inside)[order]]
    bar.update(res[0])
    lengths = _line_lengths(worst, hp)                        # (n_z, n_roll)
    area = np.trapezoid(lengths, rs, axis=1)
    volume = float(np.trapezoid(area, zs)) if len(zs) > 1 else 0.0

    # maximum tilt per height: rays from the level platform
    hz = np.linspace(z0, z1, heights)
    phi = np.linspace(0.0, 2 * np.pi, directions, endpoint=False)
    Zr, Pr = np.meshgrid(hz, phi, indexing="ij")
    start = _poses(p, Zr, 0.0, 0.0).reshape(-1, 6)
    direc = np.zeros_like(start)
    direc[:, 3], direc[:, 4] = np.cos(Pr).ravel(), np.sin(Pr).ravel()
    level_ok = admissible(p, start, tol=tol)
    tilt = np.full(start.shape[0], np.nan)
    bind = np.full(start.shape[0], -1)
    counted = 0                         # heights of the tilt scan shown on the bar
    if level_ok.any():
        done = [0, 0]                   # rays done, whole heights counted

        def tick(n):                    # the bar counts whole heights (integers)
            done[0] += n
            whole = min(done[0] // directions, heights)
            if whole > done[1]:
                bar.update(whole - done[1])
                done[1] = whole
        s, b_idx, _ = first_exits(p, start[level_ok], direc[level_ok], np.pi / 2, tol,
                                  step=tilt_step, block=48, progress=tick)
        ends = start[level_ok] + np.where(np.isfinite(s), s, np.pi / 2)[:, None] * \
            direc[level_ok]
        tilt[level_ok] = np.arccos(np.clip(np.cos(ends[:, 3]) * np.cos(ends[:, 4]), -1, 1))
        bind[level_ok] = b_idx
        counted = done[1]
    bar.update(heights - counted)       # the heights whose level pose is not admissible
    bar.close()
    tilt = tilt.reshape(heights, directions)
    bind = bind.reshape(heights, directions)
    t_any, t_all, b_any, b_all = [], [], [], []
    for k in range(heights):
        if np.all(np.isnan(tilt[k])):
            t_any.append(np.nan), t_all.append(np.nan), b_any.append(None), b_all.append(None)
            continue
        i, j = int(np.nanargmax(tilt[k])), int(np.nanargmin(tilt[k]))
        t_any.append(tilt[k, i])
        t_all.append(tilt[k, j])
        b_any.append(names[bind[k, i]] if bind[k, i] >= 0 else None)
        b_all.append(names[bind[k, j]] if bind[k, j] >= 0 else None)

    # slices
    sl = []
    zk = np.linspace(z0, z1, slices + 2)[1:-1]
    sr = np.linspace(r0, r1, slice_resolution)
    sp = np.linspace(q0, q1, slice_resolution)
    for z in zk:
        pose = _poses(p, z, sr[:, None], sp[None, :])
        ev = worst_margins(p, pose, tol=tol)
        adm = ev["admissible"]
        cond = np.full(adm.shape, np.nan)
        if adm.any():
            q = np.concatenate([pose[..., 0:3], ev["theta"]], axis=-1)
            cond[adm] = homogeneous_condition(p, pose[adm], q[adm])
        reach = ev["reachable"]
        sl.append({"z": float(z), "roll": sr, "pitch": sp, "worst": ev["worst"],
                   "binding": ev["binding"].astype(np.intp), "cond": cond,
                   "type2": np.where(reach.all(-1), ev["type2"], np.nan),
                   "type1": np.where(reach, ev["type1"], np.nan)})
    loci_arr = np.concatenate(loci) if loci else np.zeros((0, 4))
    inside_arr = np.concatenate(inside) if inside else np.zeros(0, bool)
    ws = Workspace(volume=volume, box={"z": (z0, z1), "roll": (r0, r1), "pitch": (q0, q1)},
                   resolution=res, names=names,
                   grid={"z": zs, "roll": rs, "pitch": ps, "worst": worst, "binding": binding},
                   tilt={"z": hz, "max_tilt": np.array(t_any), "tilt_all_directions":
                         np.array(t_all), "binding_max": b_any, "binding_all": b_all},
                   slices=sl, loci=loci_arr,
                   characteristic_length={"platform": p.b, "actuator": p.a},
                   robot=p.source, _inside=inside_arr)
    ws.wall_time = time.perf_counter() - t_start
    return ws


# --- figures and data ----------------------------------------------------------------------------

def _colours(names):
    """A distinct colour per (limit, item) of ``names`` (qualitative palettes, no greys)."""
    import matplotlib
    pal = [c for k, c in enumerate(matplotlib.colormaps["tab10"].colors) if k != 7]
    pal += list(matplotlib.colormaps["Dark2"].colors) + list(matplotlib.colormaps["Set1"].colors)
    return {n: pal[k % len(pal)] for k, n in enumerate(names)}


def plot_slices(ws, fh):
    """The slices figure (PNG to the open binary file ``fh``): admissible roll-pitch region at
    each slice height, coloured by the condition number of J_h; outside, the region tinted by the
    binding limit (so each boundary piece shows the limit that bounds it); singularity loci."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.colors import ListedColormap, LogNorm
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    n = len(ws.slices)
    ncol = min(3, n)
    nrow = math.ceil(n / ncol)
    fig, axes = plt.subplots(nrow, ncol, figsize=(4.4 * ncol + 1.6, 3.9 * nrow + 1.6),
                             squeeze=False, layout="constrained")
    present = []
    for s in ws.slices:
        for i in np.unique(s["binding"][s["worst"] < 0]):
            if ws.names[i] not in present:
                present.append(ws.names[i])
    present.sort(key=ws.names.index)
    colours = _colours(present)
    index = {nm: k for k, nm in enumerate(present)}
    conds = np.concatenate([s["cond"][np.isfinite(s["cond"])] for s in ws.slices] + [[1.0]])
    lo, hi = np.percentile(conds, [1.0, 99.0])     # a few near-singular edge points aside
    norm = LogNorm(vmin=max(1.0, lo), vmax=max(hi, 1.01 * max(1.0, lo)))
    mesh = None
    cmap = ListedColormap([colours[nm] for nm in present] or ["w"])
    for ax, s in zip(axes.ravel(), ws.slices):
        R, P = np.degrees(s["roll"]), np.degrees(s["pitch"])
        out = s["worst"] < 0
        cat = np.full(out.shape, np.nan)
        cat[out] = [index[ws.names[i]] for i in s["binding"][out]]
        ax.pcolormesh(R, P, cat.T, cmap=cmap, vmin=-0.5, vmax=max(len(present), 1) - 0.5,
                      alpha=0.35, shading="nearest", rasterized=True)
        mesh = ax.pcolormesh(R, P, s["cond"].T, cmap="viridis", norm=norm, shading="nearest",
                             rasterized=True)
        ax.contour(R, P, s["worst"].T, levels=[0.0], colors="k", linewidths=1.2)
        if np.any(np.isfinite(s["type2"])):
            ax.contour(R, P, s["type2"].T, levels=[0.0], colors="red", linestyles="--",
                       linewidths=1.2)
        for i in range(3):
            f = s["type1"][..., i]
            if np.any(np.isfinite(f)):
                ax.contour(R, P, f.T, levels=[0.0], colors="magenta", linestyles=":",
                           linewidths=1.2)
        ax.set_title(f"z = {s['z']:.4f} m", fontsize=10)
        ax.set_xlabel("roll [deg]")
        ax.set_ylabel("pitch [deg]")
    for ax in axes.ravel()[n:]:
        ax.axis("off")
    handles = [Patch(color=colours[nm], alpha=0.5, label=f"{nm[0]} {nm[1]}") for nm in present]
    handles += [Line2D([], [], color="k", label="workspace boundary"),
                Line2D([], [], color="red", ls="--", label="type II singularity"),
                Line2D([], [], color="magenta", ls=":", label="type I singularity")]
    fig.legend(handles=handles, loc="outside lower center", ncol=min(5, len(handles)),
               fontsize=8, frameon=False,
               title="outside the workspace: tinted by the limit that binds there")
    if mesh is not None:
        cb = fig.colorbar(mesh, ax=axes, shrink=0.85, extend="both")
        cb.set_label(f"condition number of J_h (characteristic lengths: b = "
                     f"{ws.characteristic_length['platform']:.3g} m for Omega, a = "
                     f"{ws.characteristic_length['actuator']:.3g} m for theta-dot)", fontsize=8)
    fig.suptitle(f"workspace slices (x = y = home, yaw = 0): admissible roll-pitch regions, "
                 f"volume {ws.volume:.4g} m rad^2\nrobot: {ws.robot}", fontsize=10)
    fig.savefig(fh, format="png", dpi=100)
    plt.close(fig)


def plot_tilt(ws, fh):
    """Maximum tilt against height (PNG to ``fh``): in some direction and in every direction,
    markers coloured by the binding limit."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    t = ws.tilt
    colours = _colours(list(dict.fromkeys(b for b in t["binding_max"] + t["binding_all"] if b)))
    fig, ax = plt.subplots(figsize=(7.5, 4.8))
    ax.plot(t["z"], np.degrees(t["max_tilt"]), "-", color="0.4", label="max tilt (some direction)")
    ax.plot(t["z"], np.degrees(t["tilt_all_directions"]), "--", color="0.4",
            label="tilt in every direction")
    seen = set()
    for key, bkey, marker in (("max_tilt", "binding_max", "o"),
                              ("tilt_all_directions", "binding_all", "s")):
        for z, v, b in zip(t["z"], t[key], t[bkey]):
            if b is None or not np.isfinite(v):
                continue
            lab = None if b in seen else f"{b[0]} {b[1]}"
            seen.add(b)
            ax.plot(z, np.degrees(v), marker, color=colours[b], ms=6, label=lab)
    ax.set_xlabel("z [m]")
    ax.set_ylabel("tilt [deg]")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8, ncol=2)
    ax.set_title(f"maximum platform tilt per height, robot: {ws.robot}", fontsize=10)
    fig.tight_layout()
    fig.savefig(fh, format="png", dpi=110)
    plt.close(fig)


def save(ws, out):
    """Write the figures and data of a workspace into the folder ``out`` (created if needed):
    workspace.png, max_tilt.png, workspace.npz (fine grid), slices.npz, max_tilt.csv,
    singularity_loci.csv, workspace.json.  Each file is written atomically."""
    import csv
    import io
    import json

    from ..io import atomic_write, make_folder
    out = make_folder(out)
    names = np.array([f"{a} {b}" for a, b in ws.names])
    files = []

    def put(name, writer, mode="wb"):
        with atomic_write(out / name, mode) as fh:
            writer(fh)
        files.append(name)

    put("workspace.png", lambda fh: plot_slices(ws, fh))
    put("max_tilt.png", lambda fh: plot_tilt(ws, fh))
    g = ws.grid

    def npz(fh, **arrays):
        buf = io.BytesIO()
        np.savez_compressed(buf, **arrays)
        fh.write(buf.getvalue())
    put("workspace.npz", lambda fh: npz(fh, z=g["z"], roll=g["roll"], pitch=g["pitch"],
                                        worst=g["worst"], binding=g["binding"], names=names))
    put("slices.npz", lambda fh: npz(fh, z=np.array([s["z"] for s in ws.slices]),
                                     roll=ws.slices[0]["roll"], pitch=ws.slices[0]["pitch"],
                                     worst=np.array([s["worst"] for s in ws.slices]),
                                     binding=np.array([s["binding"] for s in ws.slices]),
                                     cond=np.array([s["cond"] for s in ws.slices]),
                                     type2=np.array([s["type2"] for s in ws.slices]),
                                     type1=np.array([s["type1"] for s in ws.slices]),
                                     names=names))

    def tilt_csv(fh):
        w = csv.writer(fh)
        w.writerow(["z", "max_tilt", "binding_max", "tilt_all_directions", "binding_all"])
        t = ws.tilt
        for z, a, ba, m, bm in zip(t["z"], t["max_tilt"], t["binding_max"],
                                   t["tilt_all_directions"], t["binding_all"]):
            w.writerow([repr(float(z)), repr(float(a)), " ".join(ba) if ba else "",
                        repr(float(m)), " ".join(bm) if bm else ""])
    put("max_tilt.csv", tilt_csv, "w")

    def loci_csv(fh):
        w = csv.writer(fh)
        w.writerow(["z", "roll", "pitch", "kind"])
        for z, r, pch, k in ws.loci:
            w.writerow([repr(float(z)), repr(float(r)), repr(float(pch)), LOCUS_KINDS[int(k)]])
    put("singularity_loci.csv", loci_csv, "w")
    ws.files = files + ["workspace.json"]
    put("workspace.json", lambda fh: json.dump(ws.to_dict(), fh, indent=1), "w")
    return files
