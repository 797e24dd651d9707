"""Joint loads (issue 24): the Newton-Euler reactions of pp3rss.loads, on random robots with
anisotropic inertias, centre-of-mass offsets and a payload.

Independent routes:
- each body's Newton-Euler balance, with every body's motion from finite differences of the
  explicit positions (not the model's accelerations): residual at the differences' error;
- the virtual-power identity: the actuator components of the reactions equal Q of the
  Gibbs-Appell inverse dynamics (exact: round-off);
- Exudyn's spherical-joint reactions (an index-3 DAE with a multiplier per joint), within
  Exudyn's own convergence (a second run at twice the step);
- Pinocchio's loop-closure multipliers at B_i (exact: round-off);
- the compiled kernel against the numpy reference (round-off).
"""
import json

import numpy as np
import pytest

from pp3rss import Robot, dynamics, kinematics, loads
from pp3rss.fast import loads as kernel
from pp3rss.testing import random_states, smooth_motion
from pp3rss.trajectory import Motion

from helpers import explicit_R, with_payload

SEEDS = (2, 5, 9)
EPS = np.finfo(float).eps


def test_columns_are_the_contract():
    assert loads.COLUMNS[:25] == ("t", *[f"F_A{i}_{c}" for i in (1, 2, 3) for c in "xyz"],
                                  *[f"F_B{i}_{c}" for i in (1, 2, 3) for c in "xyz"],
                                  "F_M_x", "F_M_y", "F_M_z", "N1", "N2", "N3")[:25]
    assert loads.CONTRACT_COLUMNS[-6:] == ("F_M_x", "F_M_y", "F_M_z", "N1", "N2", "N3")
    assert len(set(loads.COLUMNS)) == len(loads.COLUMNS)
    assert kernel.NCOL == len(loads.VALUES)


@pytest.mark.parametrize("seed", SEEDS)
def test_virtual_power_recovers_gibbs_appell_Q(seed):
    """The reactions' actuator components (X, Y carriages along their axes, the piston along
    e3, the rotary links about e3) are Q of eq. 16: exact, so round-off."""
    p = with_payload(seed)
    X, Xd, Xdd = random_states(p, 40, seed)
    r = loads.reactions(p, kinematics.state_from_task(p, X, Xd, Xdd))
    Q = dynamics.inverse_dynamics(p, X, Xd, Xdd)
    scale = np.abs(Q).max(axis=0)
    assert np.all(np.abs(r.actuator_forces - Q) <= 1e-12 * scale.max())


@pytest.mark.parametrize("seed", SEEDS)
def test_kernel_equals_numpy_reference(seed):
    p = with_payload(seed)
    X, Xd, Xdd = random_states(p, 40, seed + 1)
    ref = loads.table(loads.reactions(p, kinematics.state_from_task(p, X, Xd, Xdd)))
    values, Q = kernel.joint_loads(p, X, Xd, Xdd, tol=1e-3)
    # a column is compared with the largest load of its unit (forces, moments)
    assert np.abs(values - ref).max() <= 1e-12 * np.abs(ref).max()
    Q_ref = dynamics.inverse_dynamics(p, X, Xd, Xdd)
    assert np.abs(Q - Q_ref).max() <= 1e-12 * np.abs(Q_ref).max()


# --- each body's balance, with the motion from finite differences ----------------------------------

H = 1e-3                          # time step of the differences [s]
STENCIL = np.array([1.0, -8.0, 0.0, 8.0, -1.0]) / (12 * H)            # d/dt, error ~ H^4
STENCIL2 = np.array([-1.0, 16.0, -30.0, 16.0, -1.0]) / (12 * H ** 2)  # d2/dt2, error ~ H^4


def positions(p, pose, q):
    """Explicit positions (..., K, 3) of the points the balances need, and R, u_i, n_i."""
    R = explicit_R(pose[3:6])
    M = pose[0:3]
    B = np.array([pose[0], pose[1], 0.0])
    th = q[3:6]
    u = np.stack([np.cos(th), np.sin(th), np.zeros(3)], axis=1)
    A = B + p.a * u
    Bi = M + (R @ (p.b * p.v_prime).T).T
    n = (Bi - A) / p.l
    G_l = A + p.c_l * n
    G_a = B + p.c_a * u
    G_P = M + R @ p.platform_body.com
    return {"R": R, "M": M, "B": B, "u": u, "A": A, "Bi": Bi, "n": n, "G_l": G_l, "G_a": G_a,
            "G_P": G_P, "th": th}


@pytest.mark.parametrize("seed", (4, 7))
def test_each_body_balances_with_finite_difference_motion(seed):
    """Newton-Euler of every body (forces, and moments about its own centre of mass: another
    point than the library's) with the reported reactions, the body accelerations from 5-point
    differences of the explicit positions along a smooth motion.  Error of the differences: the
    truncation (H w)^4 / 30 ~ 1e-12 relative (w < 8 rad/s) and the round-off
    ~ 18 eps |x| / H^2 ~ 4e-9 m/s^2 (|x| < 1 m), times masses and inertias of at most ~100:
    4e-7 N, under 1e-9 of the largest load (~600 N).  The bar is 1e-8 of it (measured: 1.3e-11
    for seed 4);
    the middle links' centre of mass moved by 0.1 % gives 6.5e-5."""
    p = with_payload(seed)
    t0 = np.array([0.1, 0.37, 0.62])
    offs = np.arange(-2, 3) * H
    tt = (t0[:, None] + offs[None, :]).ravel()
    pose, pd, pdd = smooth_motion(p, tt, seed=3)
    q = kinematics.inverse_kinematics(p, pose, continuous=True)
    pos = [positions(p, pose[k], q[k]) for k in range(tt.size)]
    robot = Robot(p)
    mid = 2 + 5 * np.arange(t0.size)
    m = Motion(tt[mid], pose[mid], pd[mid], pdd[mid])
    values, _ = loads.joint_loads(robot, m, backend="numpy")
    Q = dynamics.inverse_dynamics(p, pose[mid], pd[mid], pdd[mid])
    col = {c: values[:, k] for k, c in enumerate(loads.VALUES)}
    vec = lambda name, k: np.array([col[f"{name}_{c}"][k] for c in "xyz"])  # noqa: E731
    g = p.gravity
    body = p.platform_body
    e3 = np.array([0.0, 0.0, 1.0])
    scale = np.abs(values).max()
    worst = 0.0
    for k in range(t0.size):
        seq = pos[5 * k:5 * k + 5]

        def d1(key, seq=seq):
            return np.tensordot(STENCIL, np.array([s[key] for s in seq]), axes=1)

        def d2(key, seq=seq):
            return np.tensordot(STENCIL2, np.array([s[key] for s in seq]), axes=1)
        c = seq[2]
        res = []
        F_A = np.array([vec(f"F_A{i}", k) for i in (1, 2, 3)])
        F_B = np.array([vec(f"F_B{i}", k) for i in (1, 2, 3)])
        F_M = vec("F_M", k)
        # middle links: zero spin about n_i (the model's and Exudyn's), omega = n x n-dot
        n, nd, ndd = c["n"], d1("n"), d2("n")
        for i in range(3):
            w = np.cross(n[i], nd[i])
            al = np.cross(n[i], ndd[i])
            I = p.I_lt * (np.eye(3) - np.outer(n[i], n[i])) + p.I_la * np.outer(n[i], n[i])
            res.append(F_A[i] - F_B[i] + p.m_l * (g - d2("G_l")[i]))
            res.append(np.cross(c["A"][i] - c["G_l"][i], F_A[i])
                       + np.cross(c["Bi"][i] - c["G_l"][i], -F_B[i])
                       - (I @ al + np.cross(w, I @ w)))
            # axial force: mean of the tension on either side of G
            N = 0.5 * ((-F_B[i]) @ n[i] - F_A[i] @ n[i])
            res.append(np.array([col[f"N{i + 1}"][k] - N]))
        # platform, about its centre of mass: Omega^ = R-dot R^T, Omega-dot^ = R'' R^T + R' R'^T
        Rm, Rd, Rdd = c["R"], d1("R"), d2("R")
        Wh = Rd @ Rm.T
        Wdh = Rdd @ Rm.T + Rd @ Rd.T
        Om = np.array([Wh[2, 1], Wh[0, 2], Wh[1, 0]])
        Omd = np.array([Wdh[2, 1], Wdh[0, 2], Wdh[1, 0]])
        Ip = Rm @ body.inertia @ Rm.T
        res.append(F_B.sum(0) + F_M + body.mass * (g - d2("G_P")))
        res.append(sum(np.cross(c["Bi"][i] - c["G_P"], F_B[i]) for i in range(3))
                   + np.cross(c["M"] - c["G_P"], F_M) - (Ip @ Omd + np.cross(Om, Ip @ Om)))
        # rotary links, about their centres of mass; the actuator torque is Gibbs-Appell's
        thdd = d2("th")
        for i in range(3):
            F_R = vec(f"F_R{i + 1}", k)
            M_R = np.array([col[f"M_R{i + 1}_x"][k], col[f"M_R{i + 1}_y"][k], Q[k, 3 + i]])
            res.append(F_R - F_A[i] + p.m_a * (g - d2("G_a")[i]))
            res.append(np.cross(c["B"] - c["G_a"][i], F_R) + M_R
                       + np.cross(c["A"][i] - c["G_a"][i], -F_A[i])
                       - (p.I_a - p.m_a * p.c_a ** 2) * thdd[i] * e3)
        # piston (point mass at M): guide and actuator force, moment about M zero
        F_b = np.array([col["F_P_x"][k], col["F_P_y"][k], Q[k, 2]])
        M_P = np.array([col["M_P_x"][k], col["M_P_y"][k], 0.0])
        res.append(F_b - F_M + p.m_z * (g - d2("M")))
        res.append(M_P + np.cross(c["B"] - c["M"], F_b))
        # Y carriage (point mass at B): rails x, z, actuator y; moment about B
        F_XY = np.array([col["F_Y_x"][k], Q[k, 1], col["F_Y_z"][k]])
        M_XY = vec("M_Y", k)
        F_Rs = sum(vec(f"F_R{i}", k) for i in (1, 2, 3))
        M_Rs = sum(np.array([col[f"M_R{i + 1}_x"][k], col[f"M_R{i + 1}_y"][k], Q[k, 3 + i]])
                   for i in range(3))
        res.append(F_XY - F_Rs - F_b + p.m_y * (g - d2("B")))
        res.append(M_XY - M_Rs - M_P)
        # X carriage: rails y, z, actuator x
        F_GX = np.array([Q[k, 0], col["F_X_y"][k], col["F_X_z"][k]])
        aX = np.array([d2("B")[0], 0.0, 0.0])
        res.append(F_GX - F_XY + p.m_x * (g - aX))
        res.append(vec("M_X", k) - M_XY)
        worst = max(worst, max(np.abs(r).max() for r in res))
    assert scale > 100.0
    assert worst <= 1e-8 * scale, worst / scale


def test_loads_refuse_an_unreachable_sample_by_name():
    from pp3rss.errors import Pp3rssError
    robot = Robot.paper()
    pose = np.tile(robot.home, (3, 1))
    pose[1, 2] = 5.0
    m = Motion(np.array([0.0, 0.1, 0.2]), pose, np.zeros((3, 6)), np.zeros((3, 6)))
    with pytest.raises(Pp3rssError, match="t = 0.1"):
        loads.joint_loads(robot, m)


# --- summary, ratings, usage ----------------------------------------------------------------------

def test_summary_and_usage_against_a_scan():
    p = with_payload(2)
    robot = Robot(p)
    t = np.arange(0.0, 0.2 + 1e-12, 1e-3)
    m = Motion(t, *smooth_motion(p, t, seed=1))
    values, _ = loads.joint_loads(robot, m)
    acc = loads.LoadsAccumulator()
    for j in range(0, t.size, 64):                      # in pieces, as the pipeline feeds it
        acc.update(t[j:j + 64], values[j:j + 64])
    s = acc.result()
    magA2 = np.linalg.norm(values[:, 3:6], axis=1)
    assert s["peak"]["A2"]["value"] == magA2.max()
    assert s["peak"]["A2"]["t"] == t[np.argmax(magA2)]
    assert s["rms"]["A2"]["value"] == pytest.approx(
        np.sqrt(np.trapezoid(magA2 ** 2, t) / (t[-1] - t[0])), rel=1e-12)
    rows = loads.usage(s, {"load_A": 0.9 * magA2.max(), "load_M": 1e9})
    a2 = [r for r in rows if r["item"] == "A2"][0]
    assert a2["used"] == pytest.approx(1 / 0.9) and a2["t"] == s["peak"]["A2"]["t"]
    assert {r["item"] for r in rows} == {"A1", "A2", "A3", "M"}
    assert any(v.startswith("load_A A2") for v in loads.violations(rows))
    assert not any("load_M" in v for v in loads.violations(rows))


def test_ratings_are_parsed_with_clear_errors(tmp_path):
    from pp3rss.errors import Pp3rssError
    from importlib import resources
    src = resources.files("pp3rss").joinpath("data/paper.toml").read_text(encoding="utf-8")
    f = tmp_path / "r.toml"
    f.write_text(src + "\n[limits.joints]\nload_A = 900.0\nload_M = 2500.0\n")
    r = Robot.from_toml(f)
    assert loads.ratings(r.params) == {"load_A": 900.0, "load_M": 2500.0}
    f.write_text(src + "\n[limits.joints]\nload_B = -1\n")
    with pytest.raises(Pp3rssError, match=r"limits\.joints\.load_B.*> 0"):
        Robot.from_toml(f)
    f.write_text(src + "\n[limits.joints]\nload_B = \"a lot\"\n")
    with pytest.raises(Pp3rssError, match=r"limits\.joints\.load_B"):
        Robot.from_toml(f)


# --- a real engine: Exudyn's spherical-joint reactions ---------------------------------------------

def test_exudyn_spherical_joint_reactions():
    """Exudyn (every body free, every joint a constraint with its multiplier, index-3
    generalized-alpha) reports the reactions of the seven S joints; ours agree within Exudyn's
    own error, estimated as in tests/test_exudyn.py from a second run at twice the step:
    d = max |F(2h) - F(h)| / scale, err(h) <= d r^2 / (r^2 - 1) (truncation ~ h^2 or
    round-off ~ 1/h^2, whichever dominates), bar twice that; the estimate itself must be below
    1e-4 of the largest joint load, else the comparison would prove little."""
    pytest.importorskip("exudyn")
    from pp3rss.engines import exudyn_engine as ee
    p = with_payload(5)
    t = np.arange(0.0, 0.2 + 1e-12, 1e-3)
    pose, pd, pdd = smooth_motion(p, t, seed=4)
    fine = ee.simulate(p, t, pose, pd, pdd, joint_forces=True)
    coarse = ee.simulate(p, t, pose, pd, pdd, step=ee.grid_step(t, 2 * fine.step),
                         joint_forces=True)
    assert fine.spin_max < 1e-6          # the middle links keep no spin, as the model has it
    values, _ = loads.joint_loads(Robot(p), Motion(t, pose, pd, pdd))
    ours = values[:, :21]                # F_A1_x .. F_M_z
    scale = np.abs(ours).max()
    r2 = (coarse.step / fine.step) ** 2
    d = np.abs(coarse.joint_forces - fine.joint_forces).max() / scale
    bar = 2 * r2 / (r2 - 1) * d
    assert bar < 1e-4, bar
    rel = np.abs(fine.joint_forces - ours).max() / scale
    assert rel <= bar, (rel, bar)


@pytest.mark.parametrize("seed", SEEDS)
def test_pinocchio_loop_closure_forces(seed):
    """Pinocchio's multipliers of the loop closures at B_i (RNEA on the tree cut at B_i,
    projected through the closure: an exact square solve, no integrator) are the force of the
    platform on middle link i, -F_B_i: equal to round-off (measured below 4e-15 of the largest);
    the multipliers of its zero-spin rows vanish (no torque about n_i is needed)."""
    pytest.importorskip("pinocchio")
    from pp3rss.engines import pinocchio_engine as pe
    p = with_payload(seed)
    X, Xd, Xdd = random_states(p, 20, seed)
    _, lam, mu = pe.actuator_forces(p, X, Xd, Xdd, return_multipliers=True)
    F_B = loads.reactions(p, kinematics.state_from_task(p, X, Xd, Xdd)).F_B.reshape(-1, 9)
    scale = np.abs(F_B).max()
    assert np.abs(F_B + lam).max() <= 1e-12 * scale
    assert np.abs(mu).max() <= 1e-12 * scale * p.l          # a torque: force times length


# --- command line ---------------------------------------------------------------------------------

def run(capsys, *argv):
    from pp3rss.cli import main
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


@pytest.fixture
def short_motion(tmp_path, capsys):
    m = tmp_path / "heave.csv"
    assert run(capsys, "motion", "--move", "z", 0.02, 0.05, 0.5, "--sine", "yaw", 5, 1, "--deg",
               "--duration", 1.5, "--rate", 200, "--out", m)[0] == 0
    return m


def test_cli_loads_columns_summary_and_json(tmp_path, capsys, short_motion):
    import pyarrow.csv as pcsv
    import pyarrow.parquet as pq
    from pp3rss.io import read_motion
    out, js, pqf = tmp_path / "loads.csv", tmp_path / "s.json", tmp_path / "loads.parquet"
    code, text, err = run(capsys, "loads", short_motion, "--out", out, "--json", js)
    assert code == 0, err
    tab = pcsv.read_csv(out)
    assert tuple(tab.column_names) == loads.COLUMNS
    m = read_motion(short_motion)
    values, _ = loads.joint_loads(Robot.paper(), m)
    got = np.column_stack([tab[c].to_numpy() for c in loads.VALUES])
    assert np.array_equal(got, values)              # shortest exact representation
    s = json.loads(js.read_text())
    k = int(np.argmax(np.linalg.norm(values[:, 18:21], axis=1)))
    assert s["peak"]["M"]["value"] == pytest.approx(np.linalg.norm(values[k, 18:21]), rel=1e-15)
    assert s["peak"]["M"]["t"] == m.t[k]
    assert set(s["rms"]) == set(loads.ITEMS)
    for item in ("A1", "B3", "M", "N2", "bearing1 moment", "guide force", "X rails moment"):
        assert item in text
    assert run(capsys, "loads", short_motion, "--out", pqf)[0] == 0
    assert tuple(pq.read_table(pqf).column_names) == loads.COLUMNS


def test_cli_loads_bad_input(tmp_path, capsys, short_motion):
    code, _, err = run(capsys, "loads", tmp_path / "missing.csv")
    assert code == 1 and "missing.csv" in err and "Traceback" not in err
    code, _, err = run(capsys, "loads", short_motion, "--out", tmp_path / "l.xlsx")
    assert code == 1 and "l.xlsx" in err
    # an unreachable sample: named by its time, and no output file appears
    text = short_motion.read_text().splitlines()
    row = text[50].split(",")
    row[3] = "3.0"                                       # z = 3 m: the legs cannot close
    text[50] = ",".join(row)
    bad = tmp_path / "bad.csv"
    bad.write_text("\n".join(text) + "\n")
    out = tmp_path / "l.csv"
    code, _, err = run(capsys, "loads", bad, "--out", out)
    assert code == 1 and "bad.csv" in err and f"t = {float(row[0]):g}" in err, err
    assert not out.exists()


def test_cli_check_and_sizing_loads(tmp_path, capsys, short_motion):
    from importlib import resources
    src = resources.files("pp3rss").joinpath("data/paper.toml").read_text(encoding="utf-8")
    m = __import__("pp3rss.io", fromlist=["read_motion"]).read_motion(short_motion)
    values, _ = loads.joint_loads(Robot.paper(), m)
    peak_A = np.linalg.norm(values[:, 0:9].reshape(-1, 3, 3), axis=2).max()
    k = int(np.argmax(np.linalg.norm(values[:, 0:3], axis=1)))
    rig = tmp_path / "rig.toml"
    rig.write_text(src + f"\n[limits.joints]\nload_A = {float(0.95 * peak_A)!r}\nload_M = 1e6\n")
    js = tmp_path / "c.json"
    code, out, err = run(capsys, "check", short_motion, "--robot", rig, "--loads", "--json", js)
    assert code == 3, err
    assert "load_A A1" in out and f"t = {m.t[k]:.6g} s" in out
    d = json.loads(js.read_text())
    assert d["feasible"] is False and d["loads"]["violations"]
    assert {r["item"] for r in d["loads"]["usage"]} == {"A1", "A2", "A3", "M"}
    rig.write_text(src + f"\n[limits.joints]\nload_A = {float(1.05 * peak_A)!r}\n")
    assert run(capsys, "check", short_motion, "--robot", rig, "--loads")[0] == 0
    code, out, err = run(capsys, "sizing", short_motion, "--robot", rig, "--loads", "--json", js)
    assert code == 0, err
    s = json.loads(js.read_text())["motions"][str(short_motion)]["loads"]
    assert s["usage"][0]["used"] == pytest.approx(1 / 1.05, rel=1e-12) and not s["violations"]


def test_readme_example_numbers():
    """The README's `pp3rss loads` example (example rig, Table 1 yaw): its printed peaks, RMS
    and times are what the command computes now."""
    import re
    from pathlib import Path
    from pp3rss.motions import test_motion
    from pp3rss.pipeline import loads_file
    from pp3rss.rig import example_robot
    text = (Path(__file__).resolve().parents[1] / "README.md").read_text()
    assert "pp3rss loads yaw.csv --robot $R" in text
    robot = example_robot()
    s = loads_file(robot, test_motion("yaw", robot.home))
    rows = re.findall(r"^    (\S.*?\S)\s+peak\s+(\S+) (?:N m|N)\s+\(t = (\S+) s\)\s+RMS\s+(\S+)",
                      text, flags=re.M)
    assert len(rows) >= 6
    for item, peak, t, rms in rows:
        assert float(peak) == pytest.approx(s["peak"][item]["value"], rel=1e-4), item
        assert float(t) == pytest.approx(s["peak"][item]["t"], abs=1e-9), item
        assert float(rms) == pytest.approx(s["rms"][item]["value"], rel=1e-4), item
