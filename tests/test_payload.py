"""Payload (issue 13): a robot with a payload is the robot whose platform is the combination of
both (parallel-axis theorem), on every path (numpy reference, compiled kernels, forward dynamics,
energies, Pinocchio, Exudyn); the payload's own Newton-Euler wrench, mapped to the actuators by
virtual power, is the difference it makes; the report and the README show it."""
import dataclasses
import re
import tomllib
from pathlib import Path

import numpy as np
import pytest

from pp3rss import Robot, fast, kinematics
from pp3rss.params import Record, from_mapping, verify
from pp3rss.testing import random_inertia, random_params, random_states, smooth_motion

from helpers import explicit_R

SEEDS = (1, 4, 7)


def random_payload(rng):
    """A seat-and-driver-like body: 20-90 kg, centre of mass up to 0.1 m off-centre and 0.2-0.6 m
    above M, an anisotropic inertia with random principal axes."""
    com = np.array([*rng.uniform(-0.1, 0.1, 2), rng.uniform(0.2, 0.6)])
    return Record("payload", {"mass": float(rng.uniform(20, 90)), "com": com,
                              "inertia": random_inertia(rng, 1.0, 10.0)})


def pair(seed):
    """(robot with a payload, robot whose platform is the combination, robot without)."""
    rng = np.random.default_rng(seed)
    p = random_params(seed)
    withp = verify(dataclasses.replace(p, payload=random_payload(rng)))
    body = withp.platform_body
    comb = verify(dataclasses.replace(p, m_p=body.mass, c_p=body.com, I_p=body.inertia,
                                      payload=None))
    return withp, comb, p


@pytest.mark.parametrize("seed", SEEDS)
def test_payload_is_the_combined_platform_on_every_path(seed):
    withp, comb, bare = pair(seed)
    pose, pd, pdd = random_states(withp, 40, seed)
    A, B, C = Robot(withp), Robot(comb), Robot(bare)
    scale = np.abs(A.inverse_dynamics(pose, pd, pdd, backend="numpy")).max()
    for backend in ("numpy", "numba"):
        QA = A.inverse_dynamics(pose, pd, pdd, backend=backend)
        QB = B.inverse_dynamics(pose, pd, pdd, backend=backend)
        np.testing.assert_allclose(QA, QB, rtol=0, atol=1e-12 * scale)
        # and the payload matters (the test can fail): tens of percent of the forces
        assert np.abs(QA - C.inverse_dynamics(pose, pd, pdd, backend=backend)).max() > 0.05 * scale
    np.testing.assert_allclose(A.mass_matrix(pose), B.mass_matrix(pose), rtol=1e-13,
                               atol=1e-13 * np.abs(B.mass_matrix(pose)).max())
    TA, VA = A.energy(pose, pd)
    TB, VB = B.energy(pose, pd)
    np.testing.assert_allclose(TA, TB, rtol=1e-13)
    np.testing.assert_allclose(VA - VB, 0.0, atol=1e-12 * np.abs(VB).max())
    # forward dynamics: numpy and the compiled joint-space kernel
    q = A.inverse_kinematics(pose)
    s = kinematics.state_from_task(withp, pose, pd, pdd, q=q)
    Q = A.inverse_dynamics(pose, pd, pdd)
    for k in range(5):
        a = fast.joint_accelerations(withp, q[k], s.qd[k], Q[k], pose_guess=pose[k])[0]
        b = fast.joint_accelerations(comb, q[k], s.qd[k], Q[k], pose_guess=pose[k])[0]
        np.testing.assert_allclose(a, b, rtol=1e-11, atol=1e-11 * np.abs(b).max())
        np.testing.assert_allclose(a, s.qdd[k], rtol=1e-8, atol=1e-8 * np.abs(b).max())
    np.testing.assert_allclose(fast.constants(withp), fast.constants(comb), rtol=1e-15)


def _omega(eta, eta_d, eta_dd):
    """Angular velocity and acceleration in {F} of ZYX Euler angles (roll, pitch, yaw) and their
    rates, written out: Omega = yaw' e3 + pitch' a2 + roll' a1 with a2 = Rz e2, a1 = Rz Ry e1."""
    r, p, y = eta
    rd, pd_, yd = eta_d
    rdd, pdd, ydd = eta_dd
    e3 = np.array([0.0, 0.0, 1.0])
    a2 = np.array([-np.sin(y), np.cos(y), 0.0])
    a1 = np.array([np.cos(y) * np.cos(p), np.sin(y) * np.cos(p), -np.sin(p)])
    w_z = yd * e3
    w_zy = w_z + pd_ * a2
    Om = w_zy + rd * a1
    Om_d = ydd * e3 + pdd * a2 + pd_ * np.cross(w_z, a2) + rdd * a1 + rd * np.cross(w_zy, a1)
    return Om, Om_d


@pytest.mark.parametrize("seed", SEEDS)
def test_payload_wrench_by_newton_euler_and_virtual_power(seed):
    """Q(with payload) - Q(without) = J^T w: w = [F, tau_M] the wrench the platform must exert
    on the payload at M, by Newton-Euler on the payload alone (F = m (a_G - g), tau_M = I_G alpha
    + omega x I_G omega + c x F, c = R com, I_G = R I R^T, a_G = a_M + alpha x c + omega x (omega
    x c)), and J the Jacobian [x-dot, y-dot, z-dot, Omega] = J q-dot (eqs. 9-11): virtual power.
    Independent of the parallel-axis combination."""
    withp, _, bare = pair(seed)
    pose, pd, pdd = random_states(withp, 20, seed + 100)
    A, C = Robot(withp), Robot(bare)
    dQ = A.inverse_dynamics(pose, pd, pdd) - C.inverse_dynamics(pose, pd, pdd)
    J = A.jacobian(pose)
    pl = withp.payload
    for k in range(len(pose)):
        R = explicit_R(pose[k, 3:6])
        om, al = _omega(pose[k, 3:6], pd[k, 3:6], pdd[k, 3:6])
        c = R @ pl.com
        I = R @ pl.inertia @ R.T
        aG = pdd[k, :3] + np.cross(al, c) + np.cross(om, np.cross(om, c))
        F = pl.mass * (aG - withp.gravity)
        tau = I @ al + np.cross(om, I @ om) + np.cross(c, F)
        want = J[k].T @ np.concatenate([F, tau])
        np.testing.assert_allclose(dQ[k], want, rtol=0,
                                   atol=1e-10 * max(np.abs(want).max(), 1.0))


@pytest.mark.parametrize("seed", SEEDS[:2])
def test_pinocchio_with_the_payload_as_its_own_body(seed):
    """Pinocchio appends the payload as a second body on the platform joint (it combines them
    itself): our forces agree to its round-off bound (test_pinocchio.projection_bound)."""
    pytest.importorskip("pinocchio")
    from test_pinocchio import assert_agree
    withp, comb, _ = pair(seed)
    pose, pd, pdd = random_states(withp, 12, seed + 7)
    Q = Robot(withp).inverse_dynamics(pose, pd, pdd)
    Q_pin, *_ = assert_agree(withp, pose, pd, pdd, Q)
    Q_pin2, *_ = assert_agree(comb, pose, pd, pdd, Q)          # the combined platform alike
    np.testing.assert_allclose(Q_pin, Q_pin2, rtol=0, atol=1e-9 * np.abs(Q).max())


def test_exudyn_with_the_payload():
    """Exudyn simulates the platform combined with the payload: its forces agree with ours to
    its own step-refinement bound (test_exudyn.assert_agree)."""
    pytest.importorskip("exudyn")
    from pp3rss.engines import exudyn_engine as ee
    from test_exudyn import assert_agree
    withp, _, _ = pair(11)
    t = np.arange(0.0, 0.1 + 1e-12, 1e-3)
    pose, pd, pdd = smooth_motion(withp, t, seed=5)
    c = ee.compare(withp, t, pose, pd, pdd)
    assert_agree(withp, t, pose, pd, pdd, c)


def test_report_shows_the_payload(tmp_path):
    """The parameters section is the robot file (to_toml) with its [payload] table, and the
    introduction states the payload and the combined platform."""
    from types import SimpleNamespace

    from pp3rss.document import Document, to_markdown
    from pp3rss.report import section_intro, section_parameters
    withp, _, _ = pair(1)
    ctx = SimpleNamespace(robot=Robot(withp), results={}, rate=1000.0, out=tmp_path)
    doc = Document()
    section_intro(doc, ctx)
    section_parameters(doc, ctx)
    md = to_markdown(doc)
    assert "[payload]" in md and f"mass = {withp.payload.mass!r}" in md
    assert f"Payload: {withp.payload.mass:.6g} kg" in md
    assert f"{withp.platform_body.mass:.6g} kg" in md
    back = from_mapping(tomllib.loads(withp.to_toml()))
    assert back.payload.mass == withp.payload.mass


def test_readme_robot_file_example_has_payload_and_drives():
    """README's robot-file example loads, with a payload and drives on every actuator."""
    text = (Path(__file__).resolve().parents[1] / "README.md").read_text()
    blocks = re.findall(r"```toml\n(.*?)```", text, re.S)
    files = [b for b in blocks if "[geometry]" in b]
    assert files, "README has no robot-file example"
    p = from_mapping(tomllib.loads(files[0]), "README example")
    assert p.payload is not None and all(p.drives.actuator(j) is not None for j in range(6))
    assert p.drives.theta.peak_torque_curve is not None
