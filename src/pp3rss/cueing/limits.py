"""Motion cueing against a rig's real limits: the cueing :class:`Workspace` derived from the
robot file's ``[limits.*]`` tables (:func:`workspace_from_limits`), and the limits checker
``pp3rss.rig.check`` as the feasibility loop's check (:func:`rig_check`).

The datasheet envelope (:func:`pp3rss.rig.envelope`) gives single-DOF numbers: how far each DOF
goes from home alone, how fast and how hard it moves at home alone.  A cueing output moves x, y,
z, roll, pitch and yaw together, so the Workspace is built to hold for the **combined** motion:

1. Excursions.  x and y: the envelope's excursions (the XY strokes; nothing else depends on
   them, the table carries the parallel part rigidly), times ``1 - limit_margin``.  z, roll,
   pitch and the tilt: a box ``z in c [z_lo, z_hi]``, ``roll in [f_1 r_lo, f_2 r_hi]``,
   ``pitch in [f_3 p_lo, f_4 p_hi]`` about home, cut by the cone ``tilt <= tilt_home + f_t
   (tau_0 - tilt_home)`` (the tilt is absolute, the angle between R e3 and e3, as cone_M), with
   [z_lo, z_hi] = ``heave_fraction`` of the envelope's z excursion about home, [r_lo, r_hi],
   [p_lo, p_hi] the envelope's roll and pitch excursions (capped by ``tilt_max``), tau_0 =
   (1 - limit_margin) cone_M (or the box's largest tilt).  A pose set passes when every pose
   of the box on a grid (5 heights x 9 x 9 roll-pitch nodes inside the cone, and 32 directions
   on the cone's rim at each height; yaw at home) keeps every normalised margin of the one
   admissibility predicate :func:`pp3rss.admissibility.evaluate` (reach, singularity, stroke,
   cones, clearances) above its threshold, min(margin, half of the home pose's own), and holds
   the gravity load within (1 - limit_margin) of every force/torque limit.  c is the largest
   factor in (0, 1] for which the level heave segment passes; then one common factor for
   f_1..f_4 and f_t, found by bisection; then each of f_1..f_4 and f_t grown on its own in
   turn (a side that binds early, such as a clearance on one side of a home pose close to it,
   does not hold back the others).  Every step keeps the box nested in the previous passing
   one's growth direction, so "passes" is monotone along each bisection.  Yaw is free (the
   coaxial rotary actuators; every margin is invariant under yaw), x and y enter no margin
   but their strokes.
2. Rates.  The actuator rates are linear in the pose rates, q-dot = C(pose) p-dot (eqs. 9-11,
   Euler-angle rates), so a box |p-dot_k| <= s_k gives |q-dot_j| <= sum_k |C_jk| s_k.  With
   C_jk the largest |C_jk| over the grid of the box, the rate bounds s are the configuration's
   ``speed`` (the cueing's demand) lowered until sum_k C_jk s_k <= (1 - limit_margin) speed_j
   for every actuator with a speed limit.  A row over its limit is brought to it by
   water-filling on its contributions C_jk s_k: the largest ones are cut to a common level
   first, so a DOF that uses little of an actuator keeps its bound.  Rows are taken in turn;
   later cuts only lower bounds, so every row stays satisfied.
3. Accelerations and efforts.  At zero pose acceleration the generalized forces are gravity
   plus a quadratic form in the pose rates, Q_j = G_j + p-dot^T A_j p-dot (eq. 16: the
   Gibbs-Appell forces are quadratic in the velocities), and likewise the actuator
   accelerations q-ddot_j = p-dot^T B_j p-dot + sum_k C_jk p-ddot_k (eq. 13).  A_j and B_j come
   from the inverse dynamics and kinematics by polarisation (6 + 15 evaluations per pose), so
   over the rate box |p-dot^T A_j p-dot| <= sum_kl |A_j,kl| s_k s_l exactly (H_j, K_j: the
   largest over the grid).  With D_jk = the largest |dQ_j / dp-ddot_k| and G_j the largest
   |gravity load|, the acceleration bounds a are the configuration's ``accel`` lowered (again
   by water-filling) until G_j + H_j + sum_k D_jk a_k <= (1 - limit_margin) F_j for every
   force/torque limit F_j, with F_j replaced by P_j / v_j when a power limit P_j would bind at
   the actuator's largest rate v_j = sum_k C_jk s_k, and K_j + sum_k C_jk a_k <= (1 -
   limit_margin) accel_j.  Where the rate terms take more than half of what gravity leaves of a
   budget, the rates that make them are lowered first (by 0.8, repeatedly; for a power budget
   below the gravity load, the actuator's own rate).

Everything above holds at the grid poses exactly and between them up to the margins: the
bounds are a sufficient condition, not a proof for every pose, and the RMS limits (an integral
over the motion) cannot be met by bounds at all.  So every cueing output is also checked by
``pp3rss.rig.check`` (:func:`rig_check`), and the feasibility loop of :func:`pp3rss.cueing.cue`
acts on what it finds.
"""
from __future__ import annotations

import numpy as np

from ..errors import Pp3rssError
from ..names import ACTUATORS
from ..names import DOF_NAMES as DOF
#: grid of the box check: heights, roll and pitch nodes, rim directions
GRID = (5, 9, 32)
#: the coarser grid of the rate and effort sensitivities
SENS_GRID = (3, 5, 16)


def _tilt(roll, pitch):
    """Angle between R e3 and e3 [rad] for roll, pitch (any yaw): cos = cos(roll) cos(pitch)."""
    return np.arccos(np.clip(np.cos(roll) * np.cos(pitch), -1.0, 1.0))


def _rim(home_rp, tau, r_lo, r_hi, p_lo, p_hi, n):
    """(roll, pitch) about home (n, 2) on the cone tilt = tau (absolute: the angle between
    R e3 and e3) in n directions from home, clipped to the roll-pitch box along the ray where
    the box is reached first.  The set {cos(roll) cos(pitch) >= cos(tau)} within
    |roll|, |pitch| < pi/2 is convex (log cos is concave) and contains home, so each ray from
    home leaves it once: bisection."""
    phi = np.linspace(0.0, 2 * np.pi, n, endpoint=False)
    c, s = np.cos(phi), np.sin(phi)
    with np.errstate(divide="ignore", invalid="ignore"):
        box = np.minimum(np.where(c > 0, r_hi / c, np.where(c < 0, r_lo / c, np.inf)),
                         np.where(s > 0, p_hi / s, np.where(s < 0, p_lo / s, np.inf)))
    lo, hi = np.zeros(n), np.full(n, np.pi)
    for _ in range(50):
        mid = 0.5 * (lo + hi)
        r, q = home_rp[0] + mid * c, home_rp[1] + mid * s
        over = (_tilt(r, q) > tau) | (np.abs(r) >= np.pi / 2) | (np.abs(q) >= np.pi / 2)
        hi = np.where(over, mid, hi)
        lo = np.where(over, lo, mid)
    rho = np.minimum(lo, box)
    return np.stack([rho * c, rho * s], axis=-1)


def box_poses(home, z, roll, pitch, tau, grid=GRID):
    """Poses (M, 6) of the box check: heights z = [lo, hi] about home (grid[0] values), the
    roll-pitch grid (grid[1]^2 nodes of [roll] x [pitch] about home whose absolute tilt is at
    most tau) and the cone's rim (grid[2] directions); x, y, yaw at home."""
    nz, nn, nd = grid
    home = np.asarray(home, dtype=float)
    zs = np.linspace(z[0], z[1], nz)
    R, P = np.meshgrid(np.linspace(roll[0], roll[1], nn), np.linspace(pitch[0], pitch[1], nn),
                       indexing="ij")
    rp = np.stack([R.ravel(), P.ravel()], axis=-1)
    rp = rp[_tilt(home[3] + rp[:, 0], home[4] + rp[:, 1]) <= tau * (1 + 1e-12)]
    rp = np.concatenate([rp, _rim(home[3:5], tau, roll[0], roll[1], pitch[0], pitch[1], nd)])
    out = np.broadcast_to(home, (nz, rp.shape[0], 6)).copy()
    out[..., 2] += zs[:, None]
    out[..., 3] += rp[None, :, 0]
    out[..., 4] += rp[None, :, 1]
    return out.reshape(-1, 6)


def _largest(ok, hi=1.0, iters=24, lo=0.0):
    """Largest x in (lo, hi] with ok(x), assuming ok on an interval (lo, x*]; lo if none."""
    if ok(hi):
        return hi
    for _ in range(iters):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if ok(mid) else (lo, mid)
    return lo


def _water_fill(contrib, budget):
    """Level mu with sum_k min(contrib_k, mu) = budget (contrib >= 0, 0 < budget < sum)."""
    c = np.sort(contrib)[::-1]
    n = c.size
    for m in range(1, n + 1):
        # the m largest cut to mu, the rest kept: m mu + sum(c[m:]) = budget
        mu = (budget - c[m:].sum()) / m
        if m == n or mu >= c[m]:
            return max(mu, 0.0)
    return 0.0  # pragma: no cover


def _fit(bounds, coef, budget, binding, name):
    """Lower ``bounds`` (6,) so that sum_k coef_k bounds_k <= budget (water-filling); record
    ``name`` as the binding limit of every bound it lowers."""
    contrib = coef * bounds
    if contrib.sum() <= budget:
        return bounds
    mu = _water_fill(contrib, max(budget, 0.0))
    out = bounds.copy()
    cut = contrib > mu
    out[cut] = mu / coef[cut]
    for k in np.flatnonzero(cut):
        binding[k] = name
    return out


def _limit_values(p):
    """Per actuator (6,): speed, accel, effort (force/torque), power limits (inf if absent),
    and the effort's name."""
    out = {key: np.full(6, np.inf) for key in ("speed", "accel", "effort", "power")}
    names = []
    for j in range(6):
        rec = p.limits.actuator(j)
        eff = "force" if j < 3 else "torque"
        names.append(eff)
        if rec is None:
            continue
        for key, col in (("speed", "speed"), ("accel", "accel"), (eff, "effort"),
                         ("power", "power")):
            if rec[key] is not None:
                out[col][j] = float(rec[key])
    return out, names


class Sensitivities:
    """Rate, acceleration and effort sensitivities of a robot over a set of poses (M, 6):
    C (6, 6) largest |dq-dot_j / dp-dot_k| (= |dq-ddot_j / dp-ddot_k|), D (6, 6) largest
    |dQ_j / dp-ddot_k|, G (6,) largest |Q_j| at rest, and the quadratic forms A (M, 6, 6, 6)
    (Q_j - gravity) and B (M, 6, 6, 6) (q-ddot_j) in the pose rates at zero pose acceleration,
    indexed [pose, j, k, l]."""

    def __init__(self, robot, poses):
        from ..kinematics import state_from_task
        p = robot.params
        P = np.asarray(poses, dtype=float)
        M = P.shape[0]
        zero = np.zeros_like(P)
        from ..admissibility import evaluate
        q = evaluate(p, P, tol=robot.singularity_tol).q
        G = robot.inverse_dynamics(P, zero, zero, check=False)
        self.G = np.abs(G).max(axis=0)
        C = np.zeros((6, 6))
        D = np.zeros((6, 6))
        eye = np.eye(6)
        Qv = {}
        Bv = {}

        def rate_terms(v):
            V = np.broadcast_to(v, P.shape)
            return (robot.inverse_dynamics(P, V, zero, check=False) - G,
                    state_from_task(p, P, V, zero, q=q).qdd)

        for k in range(6):
            E = np.broadcast_to(eye[k], P.shape)
            C[:, k] = np.abs(state_from_task(p, P, E, zero, q=q).qd).max(axis=0)
            D[:, k] = np.abs(robot.inverse_dynamics(P, zero, E, check=False) - G).max(axis=0)
            Qv[k], Bv[k] = rate_terms(eye[k])
        A = np.zeros((M, 6, 6, 6))
        B = np.zeros((M, 6, 6, 6))
        for k in range(6):
            A[:, :, k, k], B[:, :, k, k] = Qv[k], Bv[k]
            for m in range(k + 1, 6):
                Qkm, Bkm = rate_terms(eye[k] + eye[m])
                A[:, :, k, m] = A[:, :, m, k] = 0.5 * (Qkm - Qv[k] - Qv[m])
                B[:, :, k, m] = B[:, :, m, k] = 0.5 * (Bkm - Bv[k] - Bv[m])
        self.C, self.D, self.A, self.B = C, D, A, B

    def rate_bounds(self, s):
        """(H (6,), K (6,)): the largest |Q_j - gravity| and |q-ddot_j| at zero pose
        acceleration over the rate box |p-dot_k| <= s_k, bounded by sum_kl |A_j,kl| s_k s_l."""
        s = np.asarray(s, dtype=float)
        H = np.einsum("mjkl,k,l->mj", np.abs(self.A), s, s).max(axis=0)
        K = np.einsum("mjkl,k,l->mj", np.abs(self.B), s, s).max(axis=0)
        return H, K

    def rate_participants(self, j, s, effort=True):
        """(6,) bool: the DOFs whose rates enter actuator j's rate terms (of its effort, or of
        its acceleration) at the rate bounds s."""
        F = np.abs(self.A if effort else self.B)[:, j].max(axis=0)      # (6, 6)
        c = (F @ np.asarray(s, dtype=float)) * np.asarray(s, dtype=float)
        return c > 1e-9 * max(c.max(), 1e-300)


def check_static_load(robot, keep):
    """Raise :class:`Pp3rssError` naming the actuator, its limit and the load when the gravity
    load of the home pose, Q_j = G_j(home) (eq. 16 at rest), exceeds a force or torque limit or
    an RMS limit (a vehicle at rest gives the home pose: no motion about it can be feasible),
    or leaves less than the margin ``1 - keep`` of a force or torque limit."""
    from ..io import FORCE_COLUMNS
    p = robot.params
    home = np.asarray(p.home, dtype=float)
    G = robot.inverse_dynamics(home[None], np.zeros((1, 6)), np.zeros((1, 6)), check=False)[0]
    for j, act in enumerate(ACTUATORS):
        rec = p.limits.actuator(j)
        if rec is None:
            continue
        eff, unit = ("force", "N") if j < 3 else ("torque", "N m")
        load = (f"the static load at home, {FORCE_COLUMNS[j]} = {abs(G[j]):.6g} {unit}"
                + ("" if j < 3 else f" ({act})"))
        for key in (eff, eff + "_rms"):
            lim = rec[key]
            if lim is not None and abs(G[j]) > lim:
                what = ("the rig cannot hold its platform" if key == eff else
                        "a vehicle at rest gives the home pose, already over the RMS limit")
                raise Pp3rssError(f"{p.source}: {load}, exceeds {rec.table}.{key} = "
                                  f"{lim:.6g} {unit}: {what}")
        lim = rec[eff]
        if lim is not None and abs(G[j]) > keep * lim:
            raise Pp3rssError(f"{p.source}: {load}, leaves less than workspace.limit_margin "
                              f"= {1 - keep:g} of {rec.table}.{eff} = {lim:.6g} {unit} "
                              f"(lower workspace.limit_margin)")


def _thresholds(ev_home, cfg_ws):
    """Per admissibility column: min(margin of its kind, half the home pose's own)."""
    kind = {"reach": cfg_ws["reach_margin"], "singularity": cfg_ws["singularity_margin"]}
    m = cfg_ws["limit_margin"]
    base = np.array([kind.get(lim, m) for lim, _ in ev_home.names])
    return np.minimum(base, 0.5 * ev_home.normalised)


def workspace_from_limits(robot, cfg_ws):
    """The fields (a dict: home, lower, upper, speed, accel, tilt, source, notes) of the
    cueing :class:`~pp3rss.cueing.workspace.Workspace` of a robot with limits (module
    docstring): excursions, rates, accelerations and tilt that hold for combined motions.

    robot : :class:`~pp3rss.Robot` whose file gives ``[limits.*]``; cfg_ws : the [workspace]
    table of the cueing configuration.  The bounds' origins are in ``notes``.
    """
    from ..admissibility import evaluate
    from ..rig.envelope import check_home_admissible, excursions
    p = robot.params
    check_home_admissible(robot)
    home = np.array(p.home, dtype=float)
    tol = robot.singularity_tol
    margin = cfg_ws["limit_margin"]
    keep = 1.0 - margin
    check_static_load(robot, keep)
    lim, eff_names = _limit_values(p)
    ev_home = evaluate(p, home, tol=tol)
    thr = _thresholds(ev_home, cfg_ws)
    exc = excursions(robot)
    notes = {}

    def about_home(d, j, cap=None):
        e = exc[d]
        lo = -np.inf if e["min"] is None else e["min"] - home[j]
        hi = np.inf if e["max"] is None else e["max"] - home[j]
        if cap is not None:
            lo, hi = max(lo, -cap), min(hi, cap)
        return lo, hi, e

    def binding(b):
        return "-" if b is None else f"{b['limit']} {b['item']}"

    # x, y: the strokes (or the configuration's range without one), times (1 - margin)
    lower, upper = np.zeros(6), np.zeros(6)
    for j, d in enumerate(("x", "y")):
        lo, hi, e = about_home(d, j)
        given = cfg_ws[d]
        if not np.isfinite(lo) or not np.isfinite(hi):
            fallback = np.array([-0.5, 0.5]) if given is None else given
            lo = keep * lo if np.isfinite(lo) else fallback[0]
            hi = keep * hi if np.isfinite(hi) else fallback[1]
        else:
            lo, hi = keep * lo, keep * hi
        if given is not None:
            lo, hi = max(lo, given[0]), min(hi, given[1])
        lower[j], upper[j] = lo, hi
        notes[d] = (f"limits: excursion [{lo:.4g}, {hi:.4g}] m about home "
                    f"({binding(e['binding_min'])} / {binding(e['binding_max'])}, "
                    f"{keep:g} of it)")

    static = np.isfinite(lim["effort"])

    def admissible(poses):
        ev = evaluate(p, poses, tol=tol)
        if not np.all(ev.normalised >= thr):
            return False
        if np.any(static):
            G = np.abs(robot.inverse_dynamics(poses, np.zeros_like(poses), np.zeros_like(poses),
                                              check=False))
            if np.any(G[:, static] > keep * lim["effort"][static]):
                return False
        return True

    # z: heave_fraction of the envelope's level excursion, shrunk until the level segment passes
    zlo, zhi, ez = about_home("z", 2)
    if not (np.isfinite(zlo) and np.isfinite(zhi)):
        raise Pp3rssError(f"{p.source}: the heave (z) excursion is unbounded; give a stroke in "
                          f"[limits.q_z]")
    f = cfg_ws["heave_fraction"]
    z_range = np.array([f * zlo, f * zhi])
    if cfg_ws["z"] is not None:
        z_range = np.array([max(z_range[0], cfg_ws["z"][0]), min(z_range[1], cfg_ws["z"][1])])
    level = np.zeros(2)

    def z_ok(c):
        return admissible(box_poses(home, c * z_range, level, level, 0.0, (9, 1, 1)))
    cz = _largest(z_ok)
    if cz <= 0:
        raise Pp3rssError(f"{p.source}: no heave about home keeps the admissibility margins "
                          f"(lower workspace.limit_margin)")
    z_range = cz * z_range
    notes["z"] = (f"limits: level excursion [{zlo:.4g}, {zhi:.4g}] m about home "
                  f"({binding(ez['binding_min'])} / {binding(ez['binding_max'])}), "
                  f"{f * cz:.4g} of it used")

    # roll, pitch, tilt: the envelope's excursions and cone_M; a common factor first, then each
    # of the four sides and the tilt grown on its own (a side that binds early does not hold
    # back the others)
    cap = cfg_ws["tilt_max"]
    rlo, rhi, er = about_home("roll", 3, cap)
    plo, phi_, ep = about_home("pitch", 4, cap)
    ranges = {"roll": [rlo, rhi], "pitch": [plo, phi_]}
    for d in ("roll", "pitch"):
        if cfg_ws[d] is not None:
            ranges[d] = [max(ranges[d][0], cfg_ws[d][0]), min(ranges[d][1], cfg_ws[d][1])]
    sides0 = np.array(ranges["roll"] + ranges["pitch"])
    cone = p.limits.joints.cone_M
    tilt_home = float(_tilt(home[3], home[4]))
    corners = [float(_tilt(home[3] + a, home[4] + b)) for a in sides0[:2] for b in sides0[2:]]
    tau0 = max(corners)
    if cone is not None:
        tau0 = min(tau0, keep * float(cone))
    if cfg_ws["tilt"] is not None:
        tau0 = min(tau0, float(cfg_ws["tilt"]))
    tau0 = max(tau0, tilt_home)

    def box_ok(f_sides, f_tilt):
        sd = sides0 * f_sides
        return admissible(box_poses(home, z_range, sd[:2], sd[2:],
                                    tilt_home + f_tilt * (tau0 - tilt_home)))
    s = _largest(lambda x: box_ok(np.full(4, x), x))
    if s <= 0:
        raise Pp3rssError(f"{p.source}: no tilt keeps the admissibility margins over the heave "
                          f"range {z_range.tolist()} m (lower workspace.heave_fraction)")
    fs, ft = np.full(4, s), s
    for i in range(4):
        def side_ok(x, i=i):
            trial = fs.copy()
            trial[i] = x
            return box_ok(trial, ft)
        fs[i] = _largest(side_ok, lo=fs[i])
    ft = _largest(lambda x: box_ok(fs, x), lo=ft)
    sides = sides0 * fs
    lower[2:5] = z_range[0], sides[0], sides[2]
    upper[2:5] = z_range[1], sides[1], sides[3]
    lower[5], upper[5] = -np.inf, np.inf
    tilt = tilt_home + ft * (tau0 - tilt_home)
    notes["tilt"] = (f"limits: roll {np.round(sides0[:2], 4).tolist()} "
                     f"({binding(er['binding_min'])} / {binding(er['binding_max'])}), pitch "
                     f"{np.round(sides0[2:], 4).tolist()} ({binding(ep['binding_min'])} / "
                     f"{binding(ep['binding_max'])}) rad about home, tilt {tau0:.4g} rad "
                     f"(absolute; cone_M {cone}, margin {margin:g}); used "
                     f"{np.round(fs, 4).tolist()} of the sides and {ft:.4g} of the tilt beyond "
                     f"home's {tilt_home:.4g} rad, admissible over the heave range")

    # rates and accelerations over the box (sensitivities on a coarser grid)
    sens = Sensitivities(robot, box_poses(home, z_range, np.array([lower[3], upper[3]]),
                                          np.array([lower[4], upper[4]]), tilt, SENS_GRID))

    def effort_name(j, v):
        """'power' where the power limit at the actuator's largest rate binds, else
        'force' / 'torque'."""
        return ("power" if v[j] > 0 and lim["power"][j] / v[j] < lim["effort"][j]
                else eff_names[j])

    speed = np.array(cfg_ws["speed"], dtype=float)
    accel = np.array(cfg_ws["accel"], dtype=float)
    sb, ab = [None] * 6, [None] * 6
    for _ in range(60):
        for j in range(6):
            if np.isfinite(lim["speed"][j]):
                speed = _fit(speed, sens.C[j], keep * lim["speed"][j], sb,
                             f"speed {ACTUATORS[j]}")
        H, K = sens.rate_bounds(speed)
        v = sens.C @ speed
        with np.errstate(divide="ignore", invalid="ignore"):
            budget = keep * np.minimum(lim["effort"], np.where(v > 0, lim["power"] / v, np.inf))
        # the rate terms may take at most half of what gravity leaves of a budget: lower the
        # rates that make them (or, for a power budget below gravity, the actuator's own)
        short = []
        for j in range(6):
            left = budget[j] - sens.G[j]
            if np.isfinite(budget[j]) and not (left > 0 and H[j] <= 0.5 * left):
                part = (sens.rate_participants(j, speed) if budget[j] > sens.G[j]
                        else sens.C[j] > 1e-12 * sens.C[j].max())
                short.append((j, part, effort_name(j, v)))
            if np.isfinite(lim["accel"][j]) and not K[j] <= 0.5 * keep * lim["accel"][j]:
                short.append((j, sens.rate_participants(j, speed, effort=False), "accel"))
        if not short:
            break
        for j, part, what in short:
            speed = np.where(part, 0.8 * speed, speed)
            for k in np.flatnonzero(part):
                sb[k] = f"{what} {ACTUATORS[j]} (rate terms)"
    else:
        raise Pp3rssError(f"{p.source}: no rates leave an effort or acceleration budget "
                          f"(the rate terms keep using more than half of what gravity leaves)")
    for j in range(6):
        if np.isfinite(budget[j]):
            accel = _fit(accel, sens.D[j], budget[j] - sens.G[j] - H[j], ab,
                         f"{effort_name(j, v)} {ACTUATORS[j]}")
        if np.isfinite(lim["accel"][j]):
            accel = _fit(accel, sens.C[j], keep * lim["accel"][j] - K[j], ab,
                         f"accel {ACTUATORS[j]}")
    notes["speed"] = {d: (f"limit {sb[k]}" if sb[k] else "configuration (demand)")
                      for k, d in enumerate(DOF)}
    notes["accel"] = {d: (f"limit {ab[k]}" if ab[k] else "configuration (demand)")
                      for k, d in enumerate(DOF)}
    notes["method"] = ("rates and accelerations: the configuration's demands lowered until the "
                       "linearised actuator limits hold over the box (pp3rss.cueing.limits)")
    return dict(home=home, lower=lower, upper=upper, speed=speed, accel=accel, tilt=tilt,
                source="robot limits (pp3rss.rig) + cueing configuration", notes=notes)


# --- the limits checker as the cueing's check --------------------------------------------------

#: limits whose measured value scales with the cue (a ratio value / limit guides the gain)
PROPORTIONAL = ("speed", "accel", "force", "torque", "power", "force_rms", "torque_rms")


class rig_check:  # noqa: N801 (used like a function: rig_check(robot)(motion))
    """``check(motion) -> (feasible, first time, reason, ratio, details)`` running
    :func:`pp3rss.rig.check` (every limit of the robot file, forces and torques through the
    dynamics, RMS, power; reach and singularity).  The first violation (by first sample; an RMS
    limit, which has no time, last) is reported: ratio = worst value / limit for actuator
    limits (None for strokes, cones, clearances, reach, singularity), details = its
    ``Violation.to_dict()`` (first time None for an RMS limit: the whole motion).  ``last``
    holds the :class:`~pp3rss.rig.CheckResult` of the latest call (its ``usage``: the largest
    used fraction of every limit)."""

    def __init__(self, robot):
        self.robot = robot
        self.last = None

    def __call__(self, motion):
        from ..rig import check
        res = self.last = check(self.robot, motion)
        if res.feasible:
            return True, None, "", None, None
        v = res.violations[0]
        ratio = (abs(v.worst_value) / abs(v.limit_value)
                 if v.limit in PROPORTIONAL and v.limit_value else None)
        where = (f"worst {v.worst_value:.6g} {v.unit} at t = {v.worst_t:.6g} s"
                 if v.worst_t is not None else f"{v.worst_value:.6g} {v.unit} over the motion")
        why = f"{v.limit} {v.item}: {where}, limit {v.limit_value:.6g} {v.unit}"
        return False, v.first_t, why, ratio, v.to_dict()
