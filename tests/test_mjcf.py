"""The generated MJCF model: loads, has the YAML's masses and inertias, and its kinematics
(MuJoCo's own) put the tool where uam_fc's Arm says."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

mujoco = pytest.importorskip("mujoco")

from tolerances import ulps  # noqa: E402

from uam_fc.geometry import quat_from_euler, quat_to_rotmat  # noqa: E402
from uam_fc.model.arm import Arm  # noqa: E402
from uam_sitl.mjcf import ACTUATOR_SERVO0, ACTUATOR_THRUST0, MjcfError, build_mjcf  # noqa: E402


def _load(vp, **kw):
    m = mujoco.MjModel.from_xml_string(build_mjcf(vp, **kw))
    return m, mujoco.MjData(m)


def _body_inertia(m, name):
    b = m.body(name)
    R = quat_to_rotmat(b.iquat)
    return R @ np.diag(b.inertia) @ R.T


def test_model_loads_with_the_yaml_masses(vehicle):
    m, _ = _load(vehicle)
    assert m.nq == 7 + 3 and m.nv == 6 + 3
    assert m.nu == 3 + len(vehicle.rotors)
    names = [m.body(i).name for i in range(m.nbody)]
    assert names == ["world", "vehicle", "link1", "link2", "link3"]
    # masses and CoMs are written with repr() and parsed back by MuJoCo unchanged: exact
    assert m.body("vehicle").mass[0] == vehicle.mass
    for i, link in enumerate(vehicle.arm.links):
        assert m.body(f"link{i + 1}").mass[0] == link.mass
        assert np.array_equal(m.body(f"link{i + 1}").ipos, link.com)
    assert float(np.sum(m.body_mass)) == pytest.approx(vehicle.total_mass, abs=1e-12)
    # Inertias about the CoM: MuJoCo stores principal moments and axes (iquat); rebuild.
    assert np.allclose(m.body("vehicle").ipos, 0.0)
    np.testing.assert_allclose(_body_inertia(m, "vehicle"), vehicle.inertia, atol=1e-12)
    for i, link in enumerate(vehicle.arm.links):
        np.testing.assert_allclose(_body_inertia(m, f"link{i + 1}"), link.inertia, atol=1e-12)
    # Gravity along +z of the world (NED, z down).
    assert np.allclose(m.opt.gravity, (0.0, 0.0, vehicle.gravity))


def test_joints_actuators_and_limits_follow_the_servo_parameters(vehicle):
    m, _ = _load(vehicle)
    s = vehicle.servos
    for i, joint in enumerate(vehicle.arm.joints):
        j = m.joint(f"joint{i + 1}")
        assert j.type[0] == mujoco.mjtJoint.mjJNT_HINGE
        assert m.dof_armature[j.dofadr[0]] == pytest.approx(s.armature)
        assert m.dof_damping[j.dofadr[0]] == pytest.approx(s.damping)
        assert bool(m.jnt_limited[j.id]) and np.allclose(j.range, joint.limits)
        act = m.actuator(ACTUATOR_SERVO0 + i)
        assert act.name == f"servo{i + 1}"
        assert np.allclose(act.ctrlrange, (-s.max_torque, s.max_torque))
    for i in range(len(vehicle.rotors)):
        assert m.actuator(ACTUATOR_THRUST0 + i).name == f"thrust{i + 1}"
    m2, _ = _load(vehicle, armature=0.0, damping=0.0, joint_limits=False, gravity=0.0)
    assert np.all(m2.dof_armature == 0.0) and np.all(m2.dof_damping == 0.0)
    assert not np.any(m2.jnt_limited)
    assert np.allclose(m2.opt.gravity, 0.0)


def _tilted_mount(vp):
    """The default vehicle with the arm mounted off-centre and rotated (exercises frame 0)."""
    arm = dataclasses.replace(
        vp.arm, mount_position=np.array((0.02, -0.01, 0.08)), mount_rpy=np.array((0.1, -0.2, 0.3))
    )
    return dataclasses.replace(vp, arm=arm)


@pytest.mark.parametrize("mount", ["default", "tilted"])
def test_tool_site_matches_arm_forward_kinematics(vehicle, mount):
    if mount == "tilted":
        vehicle = _tilted_mount(vehicle)
    m, d = _load(vehicle)
    arm = Arm(vehicle.arm)
    rng = np.random.default_rng(1)
    sid = m.site("tool").id
    for _ in range(200):
        q = rng.uniform(arm.q_min, arm.q_max)
        p = rng.normal(size=3)
        quat = quat_from_euler(*rng.uniform(-np.pi, np.pi, 3))
        d.qpos[0:3], d.qpos[3:7], d.qpos[7:10] = p, quat, q
        mujoco.mj_kinematics(m, d)
        expected = p + quat_to_rotmat(quat) @ arm.forward_kinematics(q)
        np.testing.assert_allclose(d.site_xpos[sid], expected, rtol=0, atol=1e-9)
        # and each body frame is the DH frame i (origin and axes)
        Rs, os = arm.frames(q)
        R = quat_to_rotmat(quat)
        for i in range(3):
            b = m.body(f"link{i + 1}").id
            np.testing.assert_allclose(d.xpos[b], p + R @ os[i], atol=1e-9)
            np.testing.assert_allclose(d.xmat[b].reshape(3, 3), R @ Rs[i], atol=1e-9)


def test_rotor_sites_at_the_rotor_positions(vehicle):
    m, d = _load(vehicle)
    d.qpos[3] = 1.0
    mujoco.mj_kinematics(m, d)
    for i, rotor in enumerate(vehicle.rotors):
        # MuJoCo's kinematics at the identity pose: a few roundings of the rotor's distance at most
        np.testing.assert_allclose(
            d.site(f"rotor{i + 1}").xpos, rotor.position_frd, atol=ulps(4, np.linalg.norm(rotor.position_frd))
        )


def test_only_the_tool_touches_a_contact_plane(vehicle):
    # A horizontal plane 0.30 m below the vehicle CoM (surface normal up = -z NED); the
    # hanging arm (q = 0) reaches 0.41 m down, so the tool penetrates and nothing else counts.
    m, d = _load(vehicle, contact_planes=[((0.0, 0.0, 0.30), (0.0, 0.0, -1.0), 0.5)])
    d.qpos[3] = 1.0
    mujoco.mj_forward(m, d)
    assert d.ncon == 1
    c = d.contact[0]
    geoms = {m.geom(c.geom1).name, m.geom(c.geom2).name}
    assert geoms == {"plane0", "tool_geom"}
    np.testing.assert_allclose(c.frame[0:3], (0.0, 0.0, -1.0), atol=1e-12)
    assert m.geom("plane0").friction[0] == pytest.approx(0.5)
    # Folded clear of the plane: no contact.
    d.qpos[8] = -1.5
    mujoco.mj_forward(m, d)
    assert d.ncon == 0


def test_rejects_bad_inputs(vehicle):
    with pytest.raises(MjcfError, match="timestep"):
        build_mjcf(vehicle, timestep=0.0)
    with pytest.raises(MjcfError, match="normal"):
        build_mjcf(vehicle, contact_planes=[((0, 0, 0), (0, 0, 0), 0.1)])
    with pytest.raises(MjcfError, match="friction"):
        build_mjcf(vehicle, contact_planes=[((0, 0, 0), (0, 0, 1), -1.0)])
    with pytest.raises(MjcfError, match="integrator"):
        build_mjcf(vehicle, integrator="verlet")
