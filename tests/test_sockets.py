"""``pp3rss sockets`` (issue 24, item 4): socket axes that centre the S-joint cones at home on a
new geometry where the default axes fail, and the cone use of motions with both."""
import json
import tomllib

import numpy as np
import pytest

from helpers import explicit_R, explicit_geometry
from pp3rss import kinematics
from pp3rss.cli import main
from pp3rss.errors import RobotFileError
from pp3rss.io import write_motion
from pp3rss.motions import TABLE1, Motion
from pp3rss.params import from_mapping, paper_params, toml_value
from pp3rss.testing import smooth_motion

CONE = 0.45


def _toml(mapping):
    lines = []

    def walk(prefix, node):
        plain = {k: v for k, v in node.items() if not isinstance(v, dict)}
        if plain:
            lines.append(f"[{prefix}]")
            lines.extend(f"{k} = {toml_value(v)}" for k, v in plain.items())
        for k, v in node.items():
            if isinstance(v, dict):
                walk(f"{prefix}.{k}" if prefix else k, v)
    walk("", mapping)
    return "\n".join(lines) + "\n"


def new_geometry(beta=(0.0, 120.0, 240.0), roll=0.0):
    """A platform wider than the rotary links (b = 0.6 > a = 0.3): at home the links lean
    outwards by 0.72 rad, beyond 0.45 rad cones about the default axes e3 / -e3."""
    m = paper_params().to_mapping()
    m["geometry"].update(rotary_link_length=0.30, platform_radius=0.60, middle_link_length=0.80,
                         platform_joint_angles_deg=list(beta))
    m.setdefault("assembly", {})["home"] = [0.0, 0.0, 0.6, roll, 0.0, 0.0]
    m["limits"] = {"joints": {"cone_A": CONE, "cone_B": CONE}}
    return m


def link_directions(p, pose):
    """n_i (3, 3) from the points A_i, B_i built one by one (eq. 3)."""
    q = kinematics.inverse_kinematics(p, pose)
    R = explicit_R(pose[3:6])
    out = []
    for i in range(3):
        A = np.array([pose[0], pose[1], 0.0]) + p.a * np.array([np.cos(q[3 + i]),
                                                                np.sin(q[3 + i]), 0.0])
        B = pose[:3] + R @ (p.b * np.array([np.cos(p.beta[i]), np.sin(p.beta[i]), 0.0]))
        out.append((B - A) / np.linalg.norm(B - A))
    return np.array(out), q


def test_sockets_on_a_new_geometry(tmp_path, capsys):
    path = tmp_path / "new.toml"
    mapping = new_geometry()
    path.write_text(_toml(mapping))
    # the robot file is refused, and the message names the command
    with pytest.raises(RobotFileError, match=rf"cone_A': home pose has leg 1 at 0.72\d+ rad > "
                                             rf"0.45 rad .*`pp3rss sockets --robot {path}`"):
        from_mapping(tomllib.loads(path.read_text()), str(path))
    p = from_mapping(mapping, str(path), check_home=False)
    t = np.linspace(0.0, 2.0, 81)
    m = Motion(t, *smooth_motion(p, t, amplitude=(0.05, 0.05, 0.03, 0.1, 0.1, 0.5), seed=5))
    mpath = tmp_path / "m.csv"
    write_motion(mpath, m)
    out = tmp_path / "s.json"
    assert main(["sockets", "--robot", str(path), "--motion", str(mpath), "--json",
                 str(out)]) == 0
    text = capsys.readouterr().out
    snippet = text[text.index("[limits.joints]"):].split("\n\n")[0]
    axes = tomllib.loads(snippet)["limits"]["joints"]
    # pasted into the robot file, it loads: every cone holds at home
    mapping["limits"]["joints"].update(axes)
    fixed = from_mapping(tomllib.loads(_toml(mapping)), "fixed.toml")
    # the proposed axes are the link directions at home, in the rotary link's and the
    # platform's leg frames (built here from the points): each leg's angle at home is 0
    n, q = link_directions(p, p.home)
    for i in range(3):
        u = np.array([np.cos(q[3 + i]), np.sin(q[3 + i]), 0.0])
        tt = np.array([-np.sin(q[3 + i]), np.cos(q[3 + i]), 0.0])
        assert np.allclose([n[i] @ u, n[i] @ tt, n[i][2]], axes["socket_axis_A"], atol=1e-11)
        v = np.array([np.cos(p.beta[i]), np.sin(p.beta[i]), 0.0])
        w = np.array([-np.sin(p.beta[i]), np.cos(p.beta[i]), 0.0])
        assert np.allclose([-n[i] @ v, -n[i] @ w, -n[i][2]], axes["socket_axis_B"], atol=1e-11)
    # the cone use of the motion, with the file's axes and the proposed, against a scan of
    # the samples with the explicit geometry (arccos: ~1e-8 rad near 0)
    d = json.loads(out.read_text())
    assert [(r["limit"], r["item"]) for r in d["motions"]] == \
        [(c, f"leg {i}") for c in ("cone_A", "cone_B") for i in (1, 2, 3)]
    for which, params in (("current", p), ("proposed", fixed)):
        geo = [explicit_geometry(params, m.pose[k],
                                 kinematics.inverse_kinematics(params, m.pose[k])[3:])
               for k in range(t.size)]
        for r in d["motions"]:
            angles = np.array([g[(r["limit"], r["item"])] for g in geo])
            k = int(np.argmax(angles))
            u = r[which]
            assert u["angle"] == pytest.approx(angles[k], abs=1e-7), (which, r["item"])
            assert u["t"] == pytest.approx(t[k], abs=1e-12) and \
                u["used"] == pytest.approx(angles[k] / CONE, abs=1e-6)
        if which == "current":
            assert min(r["current"]["used"] for r in d["motions"]) > 1.5
        else:
            assert max(r["proposed"]["used"] for r in d["motions"]) < 0.6
    assert max(h["proposed"] for h in d["home"]) < 1e-9 < min(h["current"] for h in d["home"])


def test_sockets_default_motions_and_an_asymmetric_home(tmp_path, capsys):
    """Joint angles 0, 100, 250 deg and a home rolled by 0.15 rad: the legs' link directions
    at home differ in their frames, one axis serves the three (their normalised mean); the
    Table 1 motions by default."""
    path = tmp_path / "asym.toml"
    mapping = new_geometry(beta=(0.0, 100.0, 250.0), roll=0.15)
    path.write_text(_toml(mapping))
    out = tmp_path / "s.json"
    assert main(["sockets", "--robot", str(path), "--json", str(out)]) == 0
    d = json.loads(out.read_text())
    assert [r["motion"] for r in d["motions"]][::6] == list(TABLE1)
    p = from_mapping(mapping, str(path), check_home=False)
    n, q = link_directions(p, p.home)
    a = np.array([[n[i] @ [np.cos(q[3 + i]), np.sin(q[3 + i]), 0.0],
                   n[i] @ [-np.sin(q[3 + i]), np.cos(q[3 + i]), 0.0], n[i][2]]
                  for i in range(3)])
    assert np.ptp(a, axis=0).max() > 0.01                    # the legs differ
    mean = a.mean(axis=0) / np.linalg.norm(a.mean(axis=0))
    assert np.allclose(d["proposed"]["socket_axis_A"], mean, atol=1e-12)
    assert d["current"]["socket_axis_A"] == [0.0, 0.0, 1.0]
    # the home angles with the proposed axis: each leg's angle to the mean
    home = {(h["limit"], h["item"]): h for h in d["home"]}
    for i in range(3):
        ang = np.arccos(np.clip(a[i] @ mean, -1, 1))
        assert home[("cone_A", f"leg {i + 1}")]["proposed"] == pytest.approx(ang, abs=1e-7)
    assert "socket_axis_A = [" in capsys.readouterr().out
