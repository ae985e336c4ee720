"""The pybullet slave against the conformance kit, its URDF, pinocchio, and pybullet's own contact data."""

from __future__ import annotations

import xml.etree.ElementTree as ET

import numpy as np
import pytest

from exoframe.kinds.slave import SlaveContext, SlaveState
from exoframe.kinematics.arm_model import ArmModel
from exoframe.kinematics.rotations import quat_xyzw_to_matrix
from exoframe.testing import check_slave, figure_eight_errors_m
from exoframe_pybullet.scene import SceneConfig, SceneError, parse_scene
from exoframe_pybullet.slave import PybulletSlave

ROBOTS = ["panda", "kuka_iiwa", "xarm"]


def make(robot="panda", scene=None, dt=0.002, **kw):
    return PybulletSlave(PybulletSlave.Config(robot=robot, **kw), SlaveContext(dt_s=dt, scene=scene))


@pytest.mark.parametrize("robot", ROBOTS)
def test_conformance(robot):
    out = check_slave(lambda ctx: PybulletSlave(PybulletSlave.Config(robot=robot), ctx))
    assert out["model_error_m"] < 1e-6
    assert out["reports_wrench"]


@pytest.mark.parametrize("robot", ROBOTS)
def test_conformance_torque_mode(robot):
    out = check_slave(lambda ctx: PybulletSlave(PybulletSlave.Config(robot=robot, control_mode="torque"), ctx))
    assert out["hold_drift_rad"] < 0.01


@pytest.mark.parametrize("robot", ROBOTS)
def test_joint_limits_come_from_the_urdf(robot):
    s = make(robot)
    root = ET.parse(s.urdf_path).getroot()
    by_name = {j.get("name"): j for j in root.findall("joint")}  # top-level joints, not transmissions
    for k, name in enumerate(s.joint_names):
        lim = by_name[name].find("limit")
        assert s.q_min_rad[k] == pytest.approx(float(lim.get("lower")))
        assert s.q_max_rad[k] == pytest.approx(float(lim.get("upper")))
        assert s.dq_max_rad_s[k] == pytest.approx(float(lim.get("velocity")))


@pytest.mark.parametrize("robot", ROBOTS)
def test_reported_pose_matches_pinocchio_at_random_joints(robot):
    s = make(robot)
    s.start()
    try:
        arm = ArmModel.from_slave(s)
        rng = np.random.default_rng(1)
        st = SlaveState(s.n_dof)
        for _ in range(5):
            q = rng.uniform(s.q_min_rad, s.q_max_rad)
            for j, qj in zip(s._joint_idx, q):
                s._p.resetJointState(s.body_id, j, qj, physicsClientId=s.client_id)
            s.read(st)
            p, R = arm.fk(st.q_rad)
            assert np.allclose(st.ee_pos_m, p, atol=1e-6)
            Rq = np.array(s._p.getMatrixFromQuaternion(st.ee_quat_xyzw.tolist())).reshape(3, 3)
            assert np.allclose(Rq, R, atol=1e-6)
    finally:
        s.close()


@pytest.mark.parametrize("robot", ROBOTS)
def test_reported_pose_matches_pybullets_own_forward_kinematics(robot):
    """The pose comes from the compiled chain of the URDF; pybullet's getLinkState of the same joints, taken
    into the base frame, is the independent reference (and the path a non-revolute chain takes)."""
    s = make(robot)
    s.start()
    try:
        assert s._ee_pose is not None
        p, c = s._p, s.client_id
        rng = np.random.default_rng(3)
        fast, ref = SlaveState(s.n_dof), SlaveState(s.n_dof)
        for _ in range(5):
            for j, qj in zip(s._joint_idx, rng.uniform(s.q_min_rad, s.q_max_rad)):
                p.resetJointState(s.body_id, j, qj, physicsClientId=c)
            s.read(fast)
            pose, s._ee_pose = s._ee_pose, None  # the getLinkState path
            try:
                s.read(ref)
            finally:
                s._ee_pose = pose
            ls = p.getLinkState(s.body_id, s._ee_link, computeForwardKinematics=1, physicsClientId=c)
            pos, orn = p.multiplyTransforms(*s._world_T_base_inv, ls[4], ls[5])
            np.testing.assert_allclose(ref.ee_pos_m, pos, atol=1e-12)
            np.testing.assert_allclose(fast.ee_pos_m, pos, atol=1e-7)
            # the same rotation (pybullet agrees with pinocchio to ~1e-7 here)
            rot = np.array(p.getMatrixFromQuaternion(orn)).reshape(3, 3)
            np.testing.assert_allclose(quat_xyzw_to_matrix(fast.ee_quat_xyzw, np.zeros((3, 3))), rot, atol=1e-6)
            np.testing.assert_allclose(fast.q_rad, ref.q_rad)
            np.testing.assert_allclose(fast.wrench_n, ref.wrench_n)
    finally:
        s.close()


def test_instances_have_their_own_clients():
    a, b = make(), make()
    a.start()
    b.start()
    try:
        assert a.client_id != b.client_id
        st_a, st_b = SlaveState(7), SlaveState(7)
        a.read(st_a)
        q = st_a.q_rad.copy()
        q[0] += 0.2
        for _ in range(200):
            a.command(q, np.zeros(7))
            a.step()
            b.step()
        a.read(st_a)
        b.read(st_b)
        assert st_a.q_rad[0] == pytest.approx(q[0], abs=1e-3)
        assert st_b.q_rad[0] == pytest.approx(b.q_start_rad[0], abs=1e-3)
    finally:
        a.close()
        b.close()
    assert a.client_id == -1


def test_command_is_clipped_to_limits():
    s = make()
    s.start()
    try:
        st = SlaveState(7)
        q = s.q_start_rad.copy()
        q[[0, 3]] = s.q_max_rad[[0, 3]] + 1.0
        for _ in range(600):
            s.command(q, np.zeros(7))
            s.step()
        s.read(st)
        assert (st.q_rad <= s.q_max_rad + 1e-3).all()
        assert np.abs(st.q_rad - s.q_max_rad)[[0, 3]].max() < 0.01  # and it did go to the limit
    finally:
        s.close()


def test_scene_validation_names_the_field():
    with pytest.raises(SceneError, match=r"scene\.obstacles\.0"):
        parse_scene({"obstacles": [{"kind": "wal", "surface_m": 0.5}]})
    with pytest.raises(SceneError, match="unknown field"):
        parse_scene({"obstacles": [{"kind": "box", "center_m": [0, 0, 0], "half_extents_m": [1, 1, 1],
                                    "colour": "red"}]})
    with pytest.raises(SceneError, match="surface_m"):
        parse_scene({"obstacles": [{"kind": "wall", "surface_m": -1.0}]})
    assert parse_scene(None) == SceneConfig()
    cfg = parse_scene({"obstacles": [{"kind": "table", "top_m": 0.1}]})
    assert cfg.obstacles[0].kind == "table"


def _push(s, axis, surface_m, depth_m=0.02, ticks=600):
    """Drive the end-effector along ``axis`` (0: +x, 2: -z), ``depth_m`` beyond ``surface_m``, with IK."""
    from exoframe.kinematics.newton import DampedNewtonIK

    arm = ArmModel.from_slave(s)
    ik = DampedNewtonIK(arm)
    st = SlaveState(s.n_dof)
    s.read(st)
    p0, R0 = arm.fk(st.q_rad)
    q = st.q_rad.copy()
    goal = surface_m + depth_m if axis == 0 else surface_m - depth_m
    for k in range(ticks):
        a = min(1.0, k / (0.6 * ticks))
        target = p0.copy()
        target[axis] = p0[axis] + a * (goal - p0[axis])
        ik.solve(target, R0, q, q)
        s.command(q, np.zeros(s.n_dof))
        s.step()
    s.read(st)
    return st


def test_wall_pushes_back():
    s = make(scene={"obstacles": [{"kind": "wall", "surface_m": 0.45}]})
    s.start()
    try:
        st = _push(s, 0, 0.45)
        w = st.wrench_n
        assert w[0] < -5.0, f"the wall pushes back along -x: {w}"
        assert abs(w[0]) > 3 * np.hypot(w[1], w[2])
    finally:
        s.close()


def test_table_contact_wrench_balances_the_joint_torques():
    """Static push down onto a table with the fingers (torque mode, soft PD): F_ext from the contact points
    (normal + friction) must satisfy tau = g(q) - J^T F_ext, with tau the torques the slave applied and g, J
    from pinocchio, independent of the contact computation."""
    import pinocchio as pin

    s = make(scene={"obstacles": [{"kind": "table", "top_m": 0.40}]}, wrench_links="hand", control_mode="torque",
             torque_stiffness_per_s2=400.0, torque_damping_per_s=40.0)
    s.start()
    try:
        st = _push(s, 2, 0.40, depth_m=0.01, ticks=1500)
        w = st.wrench_n.copy()
        assert w[2] > 5.0, f"the table pushes up: {w}"
        assert abs(w[0]) > 1.0, f"friction resists the sideways squeeze of the fingers: {w}"
        assert np.abs(st.dq_rad_s).max() < 1e-3, "static"
        tau = s._tau.copy()
        full = pin.buildModelFromUrdf(s.urdf_path)
        fdata = full.createData()
        q_full = np.r_[st.q_rad, 0.02, 0.02]
        g = pin.computeGeneralizedGravity(full, fdata, q_full)[:7]
        pin.computeJointJacobians(full, fdata, q_full)
        pin.framesForwardKinematics(full, fdata, q_full)
        J = pin.getFrameJacobian(full, fdata, full.getFrameId(s.ee_frame), pin.LOCAL_WORLD_ALIGNED)[:, :7]
        predicted = g - J.T @ w
        scale = np.abs(J.T @ w).max()
        assert scale > 5.0  # the contact term matters at this tolerance
        # within 3 % of the contact torques (measured: 1.6 %); a friction sign error or a missing friction
        # term would be off by ~ 2 |J^T F_friction|, several N m here
        assert np.abs(predicted - tau).max() < 0.03 * scale, (predicted, tau)
        J_fric = np.abs(J[:3].T @ np.r_[w[:2], 0.0]).max()
        assert 2 * J_fric > 0.03 * scale * 3, "the friction term is large enough to be checked"
    finally:
        s.close()


def test_no_contact_no_wrench():
    s = make(scene={"obstacles": [{"kind": "wall", "surface_m": 0.8}]})
    s.start()
    try:
        st = SlaveState(7)
        for _ in range(20):
            s.step()
        s.read(st)
        assert np.all(st.wrench_n == 0.0)
    finally:
        s.close()


@pytest.mark.parametrize("robot", ["panda", "kuka_iiwa"])
def test_an_arm_alone_skips_the_contact_query_and_the_query_would_find_nothing(robot, monkeypatch):
    """With no obstacles the wrench is zero without asking pybullet; asking (forced) gives zero too, even
    with the arm folded onto itself (its self-contacts are not external forces)."""
    s = make(robot=robot)
    s.start()
    try:
        calls = []
        real = s._p.getContactPoints
        monkeypatch.setattr(s._p, "getContactPoints", lambda *a, **k: calls.append(1) or real(*a, **k))
        st = SlaveState(s.n_dof)
        rng = np.random.default_rng(2)
        for _ in range(30):
            q = rng.uniform(s.q_min_rad, s.q_max_rad)  # random, folded postures included
            s.command(q, np.zeros(s.n_dof))
            for _ in range(5):
                s.step()
            s.read(st)
            assert np.all(st.wrench_n == 0.0)
            fast = len(calls)
            s._obstacles.append(-1)  # force the query path
            s.read(st)
            s._obstacles.pop()
            assert len(calls) == fast + 1 and np.all(st.wrench_n == 0.0)
        assert len(calls) == 30  # only the forced reads queried
    finally:
        s.close()


def test_presets_expand_and_unknown_preset_lists_them():
    from exoframe_pybullet.scene import PRESETS

    cfg = parse_scene({"preset": "wall", "obstacles": [{"kind": "table", "top_m": 0.1}]})
    kinds = [o.kind for o in cfg.all_obstacles()]
    assert kinds == ["wall", "table"]
    with pytest.raises(SceneError, match="presets: " + ", ".join(PRESETS)):
        parse_scene({"preset": "floor"})


@pytest.mark.parametrize("preset", ["wall", "table", "box"])
def test_presets_start_clear_of_the_robot(preset):
    """The ready pose does not touch any preset obstacle: contact only comes from motion."""
    s = make(scene={"preset": preset})
    s.start()
    try:
        st = SlaveState(7)
        for _ in range(50):
            s.step()
        s.read(st)
        assert np.all(st.wrench_n == 0.0)
        assert len(s._obstacles) == 1
    finally:
        s.close()


@pytest.mark.parametrize("robot", ROBOTS)
def test_every_robot_draws_the_figure_eight_through_newton_ik(robot):
    s = make(robot)
    s.start()
    try:
        err = figure_eight_errors_m(s)
        assert np.sqrt(np.mean(err ** 2)) < 1e-3 and err.max() < 3e-3
    finally:
        s.close()


def test_a_hunt_crossley_surface_is_reported_as_not_realised():
    """pybullet's contact has a stiffness and a damping only: a scene that states the Hunt-Crossley alpha gets a
    warning naming the obstacle and the field (the MuJoCo slave realises it), and K and B still apply."""
    table = {"kind": "table", "top_m": 0.40, "contact_stiffness_n_m": 3e4, "contact_damping_n_s_m": 60.0}
    s = make(scene={"obstacles": [dict(table), dict(table, top_m=0.2, contact_dissipation_s_m=667.0)]})
    with pytest.warns(UserWarning, match=r"obstacle 1 \(table\) states contact_dissipation_s_m") as seen:
        s.start()
    try:
        assert len([w for w in seen if "contact_dissipation_s_m" in str(w.message)]) == 1
        dyn = s._p.getDynamicsInfo(s._obstacles[1], -1, physicsClientId=s._client)
        assert dyn[9] == pytest.approx(3e4) and dyn[8] == pytest.approx(60.0)  # contactStiffness, contactDamping
    finally:
        s.close()


def test_start_uses_the_client_the_joints_were_read_with_and_close_ends_every_client():
    """The URDF is loaded once per robot (set-up time): the client that read the joints is the one started; a
    robot closed (or dropped) without a start leaves no client behind."""
    import pybullet as p

    s = make()
    spare = s._spare[0]
    assert s.client_id == -1 and p.getConnectionInfo(spare)["isConnected"] == 1  # private until start
    s.start()
    assert s.client_id == spare and s._spare is None
    assert p.getNumBodies(physicsClientId=spare) == 1  # the arm, loaded once (the demo has no obstacles)
    s.close()
    assert p.getConnectionInfo(spare)["isConnected"] == 0
    unstarted = make()
    cid = unstarted._spare[0]
    unstarted.close()
    assert p.getConnectionInfo(cid)["isConnected"] == 0 and unstarted.client_id == -1
    dropped = make()
    cid = dropped._spare[0]
    del dropped
    import gc

    gc.collect()
    assert p.getConnectionInfo(cid)["isConnected"] == 0


@pytest.mark.parametrize("robot", ROBOTS)
def test_headless_load_without_visuals_is_the_same_robot(robot):
    """The headless client loads a copy of the URDF without its visual meshes (set-up time): the same joints,
    dynamics and link frames, and the same trajectory, step for step, into an obstacle."""
    import pybullet as p

    from exoframe_pybullet.physics_urdf import collision_only_text, load_physics_urdf
    from exoframe_pybullet.robots import urdf_path

    path = urdf_path(robot)
    text = collision_only_text(path)
    assert text is not None and "<visual" not in text and "<collision" in text

    def run(load):
        c = p.connect(p.DIRECT)
        try:
            p.setGravity(0, 0, -9.81, physicsClientId=c)
            b = load(c)
            n = p.getNumJoints(b, physicsClientId=c)
            info = [p.getJointInfo(b, j, physicsClientId=c) for j in range(n)]
            dyn = [p.getDynamicsInfo(b, j, physicsClientId=c) for j in range(-1, n)]
            box = p.createCollisionShape(p.GEOM_BOX, halfExtents=[0.3, 0.3, 0.02], physicsClientId=c)
            p.createMultiBody(0.0, box, basePosition=[0.0, 0.0, 0.35], physicsClientId=c)  # in the arm's way
            mov = [j for j in range(n) if info[j][2] != p.JOINT_FIXED]
            traj = []
            for k in range(300):
                p.setJointMotorControlArray(b, mov, p.POSITION_CONTROL, physicsClientId=c,
                                            targetPositions=[1.2 * np.sin(0.01 * k + j) for j in range(len(mov))])
                p.stepSimulation(physicsClientId=c)
                traj.append([s[:2] for s in p.getJointStates(b, mov, physicsClientId=c)])
            contacts = len(p.getContactPoints(bodyA=b, physicsClientId=c))
            links = [p.getLinkState(b, j, physicsClientId=c) for j in range(n)]
            return info, dyn, traj, links, contacts
        finally:
            p.disconnect(c)

    kw = dict(useFixedBase=True, flags=p.URDF_USE_INERTIA_FROM_FILE)
    full = run(lambda c: p.loadURDF(path, physicsClientId=c, **kw))
    light = run(lambda c: load_physics_urdf(p, path, c, **kw))
    assert full == light
    assert full[4] > 0  # the arm touched the box


def test_a_urdf_that_cannot_be_copied_without_visuals_loads_as_it_is(tmp_path):
    from exoframe_pybullet.physics_urdf import collision_only_text
    from exoframe_pybullet.robots import urdf_path

    bare = tmp_path / "bare.urdf"  # no visual elements: nothing to leave out
    bare.write_text('<robot name="r"><link name="a"><collision><geometry><box size="1 1 1"/></geometry>'
                    '</collision></link></robot>')
    assert collision_only_text(str(bare)) is None
    missing = tmp_path / "missing.urdf"  # a mesh not found next to it: pybullet's own search paths decide
    missing.write_text('<robot name="r"><link name="a"><visual><geometry><box size="1 1 1"/></geometry></visual>'
                       '<collision><geometry><mesh filename="package://nowhere/m.obj"/></geometry></collision>'
                       '</link></robot>')
    assert collision_only_text(str(missing)) is None
    assert collision_only_text(str(tmp_path / "absent.urdf")) is None
    assert collision_only_text(urdf_path("panda")) is not None


def _deg(a, b) -> float:
    return float(np.degrees(np.arccos(np.clip(np.dot(a, b) / np.linalg.norm(a) / np.linalg.norm(b), -1.0, 1.0))))


def test_the_contact_normal_is_the_surfaces_while_friction_tilts_the_force():
    """``contact_normal_into`` (the ReportsContactNormal capability: the contact points' normal forces, friction
    left out) gives the table's +z while the pressed hand slides along y and friction tilts the measured force
    ~26 deg off it; the wall's -x under a push; False with no contact."""
    from exoframe.kinds import ReportsContactNormal, has_capability
    from exoframe.kinematics.newton import DampedNewtonIK

    s = make(scene={"obstacles": [{"kind": "table", "top_m": 0.40}]}, wrench_links="hand", control_mode="torque",
             torque_stiffness_per_s2=400.0, torque_damping_per_s=40.0)
    assert has_capability(s, ReportsContactNormal)
    s.start()
    try:
        n = np.full(3, 7.0)
        s.step()
        s.read(SlaveState(7))
        assert not s.contact_normal_into(n) and np.all(n == 7.0)  # no contact: untouched
        st = _push(s, 2, 0.40, depth_m=0.01, ticks=600)
        arm = ArmModel.from_slave(s)
        ik = DampedNewtonIK(arm)
        _, R0 = arm.fk(st.q_rad)
        p0 = st.ee_pos_m.copy()
        p0[2] -= 0.005  # pressed
        q = st.q_rad.copy()
        tilts, errs = [], []
        for k in range(400):  # slide 4 cm along +y at 50 mm/s
            ik.solve(p0 + np.array([0.0, 0.0001 * k, 0.0]), R0, q, q)
            s.command(q, np.zeros(7))
            s.step()
            s.read(st)
            f = st.wrench_n[:3].copy()
            if k >= 100:
                assert f[2] > 5.0 and s.contact_normal_into(n)
                tilts.append(_deg(f, [0.0, 0.0, 1.0]))
                errs.append(_deg(n, [0.0, 0.0, 1.0]))
        assert min(tilts) > 15.0, min(tilts)
        assert max(errs) < 1e-6, max(errs)  # pybullet's plane-box normal is exact
    finally:
        s.close()
    w = make(scene={"obstacles": [{"kind": "wall", "surface_m": 0.45}]})
    w.start()
    try:
        _push(w, 0, 0.45)
        assert w.contact_normal_into(n)
        assert _deg(n, [-1.0, 0.0, 0.0]) < 1.0
    finally:
        w.close()
