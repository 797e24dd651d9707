"""Our Gibbs-Appell forces against independent engines: runs and error metrics (Table 3).

Engines (optional extra ``validate``): ``pinocchio`` (tree RNEA + loop-closure projection,
exact), ``exudyn`` (closed-loop index-3 time integration, forces as Lagrange multipliers) and
``mujoco`` (the exported MJCF model: its inverse dynamics projected through its loop closures,
exact; and forward, driven by our forces, the motion it makes against the motion).
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from .engines import error_scales
from .errors import MissingExtraError, Pp3rssError
from .names import FORCES

ENGINES = ("pinocchio", "exudyn", "mujoco")


def engine_module(name):
    """The engine module by name; a clear error if unknown or not installed."""
    if name == "pinocchio":
        from .engines import pinocchio_engine as mod
    elif name == "exudyn":
        from .engines import exudyn_engine as mod
    elif name == "mujoco":
        from .engines import mujoco_engine as mod
    else:
        raise Pp3rssError(f"unknown engine '{name}' (expected {', '.join(ENGINES)} or all)")
    if not mod.available():
        raise MissingExtraError(f"engine '{name}' is not installed: "
                                "pip install 'pp3rss[validate]'")
    return mod


def engine_names(choice):
    """``all`` -> every engine; otherwise the one named (checked)."""
    names = ENGINES if choice == "all" else (choice,)
    for n in names:
        engine_module(n)
    return names


@dataclass
class Comparison:
    """One engine on one motion: Q_engine (N, 6) and the metrics per actuator (each (6,)).

    peak: max |Q_ours|; mse: mean (Q_ours - Q_engine)^2 [N^2, (N m)^2] (the paper's eq. 54);
    max_abs: max |Q_ours - Q_engine|; rel: max_abs / peak (NaN for an actuator the motion does
    not load: peak below 1e-9 of the largest force, resp. torque); info: engine details.
    """

    engine: str
    Q_engine: np.ndarray
    peak: np.ndarray
    mse: np.ndarray
    max_abs: np.ndarray
    rel: np.ndarray
    info: dict = field(default_factory=dict)

    def to_dict(self):
        """JSON-ready metrics (NaN relative errors as None) and the engine's info."""
        return {"engine": self.engine, "peak": self.peak.tolist(), "mse": self.mse.tolist(),
                "max_abs": self.max_abs.tolist(),
                "rel": [None if not np.isfinite(x) else float(x) for x in self.rel],
                **self.info}

    @property
    def rel_kind(self):
        """max_abs / the motion's largest peak of the same kind (forces F, torques tau) (6,)."""
        top = error_scales(self.peak)[1]
        return self.max_abs / np.where(top > 0, top, 1.0)


def metrics(Q_ours, Q_engine):
    """peak, mse, max_abs, rel (each (6,)) of an engine's forces against ours ((N, 6) each)."""
    diff = np.asarray(Q_engine) - np.asarray(Q_ours)
    peak = np.abs(Q_ours).max(axis=0)
    max_abs = np.abs(diff).max(axis=0)
    # an actuator that this motion does not load (peak at round-off of the others of its kind,
    # e.g. F_y in surge) has no meaningful relative error: NaN, shown as "-"
    _, top, loaded = error_scales(peak)
    with np.errstate(divide="ignore", invalid="ignore"):
        rel = np.where(loaded, max_abs / np.where(loaded, peak, 1.0), np.nan)
    return peak, (diff ** 2).mean(axis=0), max_abs, rel


def run_engine(name, params, motion, Q_ours, step=None, ours_forward=None) -> Comparison:
    """Run one engine on a motion and compare with our forces Q_ours (N, 6).

    ``step``: Exudyn's integrator step [s]; None chooses it per motion from Exudyn's own
    convergence (:func:`pp3rss.engines.exudyn_engine.simulate_auto`).  For MuJoCo the step of
    its forward check (default :data:`pp3rss.engines.mujoco_engine.DEFAULT_STEP`), whose
    outcome is in ``info`` (``forward``: :func:`pp3rss.engines.mujoco_engine.forward_check`
    without its runs); ``ours_forward``, optional: a callable that returns the joint coordinates
    q (N, 6) our own forward dynamics (``pp3rss simulate``) reaches under Q_ours (linear between
    the samples); MuJoCo then runs once more under that same input and its motion is compared
    with ours (``forward["vs_simulate"]``, (6,) [m, rad]; ``forward["simulate_error"]``: how far
    that input takes our model from the motion)."""
    mod = engine_module(name)
    tic = time.perf_counter()
    info = {"version": mod.version()}
    if name == "pinocchio":
        Q = mod.actuator_forces(params, motion.pose, motion.pose_dot, motion.pose_ddot)
    elif name == "mujoco":
        Q = mod.actuator_forces(params, motion.pose, motion.pose_dot, motion.pose_ddot)
        fwd = mod.forward_check(params, motion.t, motion.pose, motion.pose_dot,
                                motion.pose_ddot, step=step)
        if ours_forward is not None:
            # both driven by the same input: the forces at the samples, linear in between
            # (what ``pp3rss simulate`` takes); the difference from the motion is then the
            # input's, the same for both (``simulate_error``)
            q_sim = np.asarray(ours_forward(), dtype=float)
            t_s = np.asarray(motion.t, dtype=float)

            def linear(tt):
                return np.stack([np.interp(tt, t_s, Q_ours[:, j]) for j in range(6)], axis=-1)

            same = mod.simulate(params, motion.t, motion.pose, motion.pose_dot,
                                motion.pose_ddot, step=fwd["step"], Q=linear)
            fwd["vs_simulate"] = np.abs(same.q - q_sim).max(axis=0)
            fwd["simulate_error"] = np.abs(q_sim - same.q_motion).max(axis=0)
        info["forward"] = {k: (v.tolist() if isinstance(v, np.ndarray) else v)
                           for k, v in fwd.items() if k != "runs"}
        info.update(step=fwd["step"])
    elif step is None:
        res, auto = mod.simulate_auto(params, motion.t, motion.pose, motion.pose_dot,
                                      motion.pose_ddot)
        Q = res.Q
        info.update(step=res.step, steps=res.n_steps, spin_max=res.spin_max,
                    candidate_steps=auto["steps"],
                    candidate_changes=auto["changes"])
    else:
        res = mod.simulate(params, motion.t, motion.pose, motion.pose_dot, motion.pose_ddot,
                           step=step)
        Q = res.Q
        info.update(step=res.step, steps=res.n_steps, spin_max=res.spin_max)
    info["wall_time"] = time.perf_counter() - tic
    return Comparison(name, Q, *metrics(Q_ours, Q), info=info)


ACTUATORS = FORCES          # the generalized force of each actuator, by its name
FORWARD_FACTOR = 2.0        # = pp3rss.engines.mujoco_engine.TOLERANCE_FACTOR (not imported:
#                             the engine module is loaded only when MuJoCo runs)
UNITS = ("N", "N", "N", "N m", "N m", "N m")


def _rel(x):
    return "-" if not np.isfinite(x) else f"{x:.2e}"


def format_comparison(c: Comparison, motion_name=""):
    """A small text table of one comparison (for the terminal)."""
    lines = [f"{motion_name} vs {c.engine} {c.info.get('version', '')}"
             + (f" (step {c.info['step']:.3g} s)" if "step" in c.info else "")]
    lines.append(f"{'actuator':10s}{'peak':>14s}{'MSE':>12s}{'max |err|':>12s}{'max rel':>11s}")
    for j, a in enumerate(ACTUATORS):
        lines.append(f"{a + ' [' + UNITS[j] + ']':10s}{c.peak[j]:14.6g}{c.mse[j]:12.3e}"
                     f"{c.max_abs[j]:12.3e}{_rel(c.rel[j]):>11s}")
    fwd = c.info.get("forward")
    if fwd:
        lines.append(f"forward: the model driven by our forces (step {fwd['step']:.3g} s, loop "
                     f"time constant {fwd['timeconst']:.3g} s), max |MuJoCo - motion| and "
                     "MuJoCo's own error estimate (step and time-constant halving):")
        sim = "vs_simulate" in fwd
        lines.append(f"{'actuator':10s}{'max |err|':>14s}{'estimate':>12s}"
                     + (f"{'vs simulate':>14s}{'simulate err':>14s}" if sim else ""))
        for j, a in enumerate(("q_x [m]", "q_y [m]", "q_z [m]", "theta1 [rad]", "theta2 [rad]",
                               "theta3 [rad]")):
            lines.append(f"{a:12s}{fwd['q_error'][j]:12.3e}{fwd['q_estimate'][j]:12.3e}"
                         + (f"{fwd['vs_simulate'][j]:14.3e}{fwd['simulate_error'][j]:14.3e}"
                            if sim else ""))
        lines.append(f"loops closed to {fwd['closure_max']:.2e} m, middle-link spin "
                     f"{fwd['spin_max']:.1e} rad/s; agreement "
                     + ("within" if fwd["ok"] else "NOT within")
                     + f" {FORWARD_FACTOR:g} x MuJoCo's own error")
    return "\n".join(lines)
