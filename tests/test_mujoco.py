"""MuJoCo models through MJX: the adapter against the planar closed forms and MuJoCo's C engine."""

import importlib

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
import pytest
from helpers import assert_close, central_difference

import jaxime
from jaxime.models import MujocoArm, mujoco_ime

# ---------------------------------------------------------------- models


def planar_mjcf(lengths, masses, com, inertia, gravity, alignment, lower, upper, gears=None):
    """A planar arm (hinges about z) whose actuator ``i`` has moment arms ``alignment[:, i]``.

    A unit column is a motor on its joint; any other column is a motor on a
    fixed tendon with coefficients ``alignment[:, i] / gear_i`` and gear ``gear_i``.
    """
    f = lambda x: repr(float(x))
    n = len(lengths)
    body = f'<site name="end" pos="{f(lengths[-1])} 0 0"/>'
    for i in reversed(range(n)):
        pos = "0 0 0" if i == 0 else f"{f(lengths[i - 1])} 0 0"
        body = (
            f'<body name="link{i}" pos="{pos}"><joint name="j{i}" type="hinge" axis="0 0 1"/>'
            f'<inertial pos="{f(com[i])} 0 0" mass="{f(masses[i])}" diaginertia="{f(inertia[i])} {f(inertia[i])} {f(inertia[i])}"/>'
            f"{body}</body>"
        )
    a = np.asarray(alignment, float)
    gears = np.ones(a.shape[1]) if gears is None else np.asarray(gears, float)
    tendons, acts = [], []
    for i in range(a.shape[1]):
        col = a[:, i]
        rng = f'ctrllimited="true" ctrlrange="{f(lower[i])} {f(upper[i])}" gear="{f(gears[i])}"'
        nz = np.nonzero(col)[0]
        if nz.size == 1 and col[nz[0]] == gears[i]:
            acts.append(f'<motor name="a{i}" joint="j{nz[0]}" {rng}/>')
        else:
            coefs = "".join(f'<joint joint="j{j}" coef="{f(col[j] / gears[i])}"/>' for j in nz)
            tendons.append(f'<fixed name="t{i}">{coefs}</fixed>')
            acts.append(f'<motor name="a{i}" tendon="t{i}" {rng}/>')
    return (
        '<mujoco><compiler angle="radian" autolimits="true"/>'
        f'<option gravity="{f(gravity[0])} {f(gravity[1])} 0"><flag contact="disable"/></option>'
        f"<worldbody>{body}</worldbody><tendon>{''.join(tendons)}</tendon><actuator>{''.join(acts)}</actuator></mujoco>"
    )


#: A small 3-D model: two hinges with different axes that move the site "hand", a third hinge
#: beyond the hand (held), an unrelated body with a slide joint, a joint motor with a gear,
#: a motor on a fixed tendon with a force range, a muscle on a spatial tendon whose force is
#: derived by MuJoCo (force = -1), a position servo, joint springs, dampers and armature.
TINY = """
<mujoco>
  <compiler angle="radian" autolimits="true"/>
  <option gravity="0.3 -1.2 -9.81"><flag contact="disable"/></option>
  <worldbody>
    <body name="other" pos="2 0 0">
      <joint name="slider" type="slide" axis="1 0 0" range="-1 1"/>
      <geom type="box" size=".1 .1 .1" mass="2"/>
    </body>
    <site name="origin" pos="0 0.05 0.2"/>
    <body name="upper" pos="0 0 0">
      <joint name="shoulder" type="hinge" axis="0 0 1" damping="0.3" stiffness="2" springref="0.2" armature="0.05" range="-2 2"/>
      <geom type="capsule" fromto="0 0 0 0.5 0 0" size="0.04" mass="1.3"/>
      <site name="via" pos="0.25 0.06 0.1"/>
      <body name="lower" pos="0.5 0 0">
        <joint name="elbow" type="hinge" axis="0 0.3 1" damping="0.1" range="-2.5 2.5"/>
        <geom type="capsule" fromto="0 0 0 0.4 0 0" size="0.03" mass="0.7"/>
        <site name="insertion" pos="0.1 0.04 0.05"/>
        <site name="hand" pos="0.4 0 0" euler="0.2 0.1 -0.3"/>
        <body name="tip" pos="0.4 0 0">
          <joint name="wrist" type="hinge" axis="0 1 0" range="-1 1"/>
          <geom type="sphere" size="0.05" mass="0.2" pos="0.05 0 0"/>
        </body>
      </body>
    </body>
  </worldbody>
  <tendon>
    <fixed name="coupled"><joint joint="shoulder" coef="0.8"/><joint joint="elbow" coef="-0.5"/></fixed>
    <spatial name="path"><site site="origin"/><site site="via"/><site site="insertion"/></spatial>
  </tendon>
  <actuator>
    <motor name="m_shoulder" joint="shoulder" gear="3" ctrlrange="-1 2"/>
    <motor name="m_coupled" tendon="coupled" gear="2" ctrlrange="-5 5" forcerange="-3 4"/>
    <muscle name="muscle" tendon="path" force="-1" scale="500" ctrlrange="0 1"/>
    <position name="servo" joint="elbow" kp="20" ctrlrange="-0.5 0.7"/>
    <motor name="m_wrist" joint="wrist" ctrlrange="-1 1"/>
  </actuator>
</mujoco>
"""


@pytest.fixture(scope="module")
def tiny_model():
    return mujoco.MjModel.from_xml_string(TINY)


@pytest.fixture(scope="module")
def tiny_arm(tiny_model):
    qpos0 = np.array(tiny_model.qpos0)
    qpos0[tiny_model.joint("wrist").qposadr[0]] = 0.4
    qpos0[tiny_model.joint("slider").qposadr[0]] = -0.3
    return MujocoArm.from_model(tiny_model, site="hand", axes="xyzrxryrz", joints=["shoulder", "elbow"], qpos0=qpos0)


PLANAR = {
    "lengths": np.array([0.9, 0.7]),
    "masses": np.array([1.4, 0.8]),
    "com": np.array([0.35, 0.3]),
    "inertia": np.array([0.09, 0.04]),
    "gravity": np.array([0.8, -9.81]),
}
#: Two mono-articular motors, a bi-articular one (fixed tendon) and one with unequal moment arms and a gear.
PLANAR_A = np.array([[1.0, 0.0, 1.0, 1.2], [0.0, 1.0, 1.0, -0.8]])
PLANAR_LO = np.array([-1.0, -0.7, -0.5, -0.4])
PLANAR_HI = np.array([1.0, 0.9, 0.5, 0.6])


@pytest.fixture(scope="module")
def planar_case(tmp_path_factory):
    xml = planar_mjcf(**PLANAR, alignment=PLANAR_A, lower=PLANAR_LO, upper=PLANAR_HI, gears=[1, 1, 1, 2])
    path = tmp_path_factory.mktemp("mjcf") / "planar.xml"
    path.write_text(xml)
    arm = jaxime.PlanarArm.create(**PLANAR)
    act = jaxime.Actuation.create(PLANAR_A, lower=PLANAR_LO, upper=PLANAR_HI)
    return str(path), arm, act, MujocoArm.from_mjcf(str(path), site="end", axes="xy")


def _postures(n, seed=0):
    rng = np.random.default_rng(seed)
    q = rng.uniform(-2.5, 2.5, (n, 2))
    q[:, 1] = rng.choice([-1, 1], n) * rng.uniform(0.4, 2.7, n)
    return q, rng.normal(size=(n, 2))


# ------------------------------------------------- the planar closed forms


def test_planar_model_matches_closed_form_dynamics(planar_case):
    _, arm, _, marm = planar_case
    q, qd = _postures(5)
    dyn, mact = marm.evaluate(q, qd)
    ref = jaxime.dynamics(arm, jnp.asarray(q), jnp.asarray(qd))
    for field in ("jacobian", "jdot_qd", "mass_matrix", "bias", "gravity"):
        assert_close(getattr(dyn, field), getattr(ref, field), rtol=1e-9, err_msg=field)
    assert_close(mact.alignment, np.broadcast_to(PLANAR_A, (5, 2, 4)), rtol=1e-12)
    assert_close(mact.lower, np.broadcast_to(PLANAR_LO, (5, 4)), rtol=1e-12)
    assert_close(mact.upper, np.broadcast_to(PLANAR_HI, (5, 4)), rtol=1e-12)
    assert marm.joints == ("j0", "j1") and marm.actuators == ("a0", "a1", "a2", "a3")


@pytest.mark.parametrize("inv_mass", [0.0, 1.7])
def test_planar_model_matches_closed_form_ime_and_polytope(planar_case, inv_mass):
    _, arm, act, marm = planar_case
    q, qd = _postures(5)
    dyn, mact = marm.evaluate(q, qd)
    ours = jaxime.extended_ime_from_dynamics(dyn, mact, inv_mass)
    ref = jaxime.extended_ime(arm, act, jnp.asarray(q), jnp.asarray(qd), inv_mass)
    for field in ("matrix", "shape_matrix", "center", "bias", "c_omp", "sigma", "w_v", "w_m", "w_r"):
        for k in range(5):
            assert_close(getattr(ours, field)[k], getattr(ref, field)[k], rtol=1e-9, err_msg=f"{field}[{k}]")
    poly = jaxime.force_polytope_from_dynamics(dyn, mact, inv_mass)
    ref_poly = jaxime.force_polytope(arm, act, jnp.asarray(q), jnp.asarray(qd), inv_mass)
    for k in range(5):
        assert_close(poly.vertices[k], ref_poly.vertices[k], rtol=1e-9)
        assert_close(poly.inradius[k], ref_poly.inradius[k], rtol=1e-9)


@pytest.mark.slow  # compiling the gradient of the MJX pipeline takes ~30 s on 2 cores
def test_gradient_through_mjx_matches_closed_form(planar_case):
    _, arm, act, marm = planar_case
    q0 = jnp.array([0.4, 1.1])

    def ours(q):
        return marm.ime(q, inv_mass=0.5).w_m

    def ref(q):
        return jaxime.extended_ime(arm, act, q, inv_mass=0.5).w_m

    g = jax.jit(jax.grad(ours))(q0)
    assert_close(g, jax.grad(ref)(q0), rtol=1e-8)
    assert_close(g, central_difference(lambda x: float(ref(jnp.asarray(x))), np.asarray(q0)), rtol=1e-6)


# ------------------------------------------------------- MuJoCo's C engine


def _c_engine(model, arm, q, qd):
    d = mujoco.MjData(model)
    d.qpos[:] = np.asarray(arm.qpos0)
    d.qpos[list(arm.qpos_ids)] = q
    d.qvel[:] = 0
    d.qvel[list(arm.dof_ids)] = qd
    mujoco.mj_forward(model, d)
    return d


def test_tiny_model_matches_c_engine(tiny_model, tiny_arm):
    m, arm = tiny_model, tiny_arm
    assert arm.joints == ("shoulder", "elbow")
    assert arm.actuators == ("m_shoulder", "m_coupled", "muscle", "servo")  # not the wrist motor
    rng = np.random.default_rng(3)
    q = rng.uniform(-1.5, 1.5, (4, 2))
    qd = rng.normal(size=(4, 2))
    dyn, act = arm.evaluate(q, qd)
    points = arm.point_position(q)
    dofs, acts = list(arm.dof_ids), list(arm.actuator_ids)
    site = m.site("hand").id
    for k in range(4):
        d = _c_engine(m, arm, q[k], qd[k])
        full = np.zeros((m.nv, m.nv))
        mujoco.mj_fullM(m, d, full)
        assert_close(dyn.mass_matrix[k], full[np.ix_(dofs, dofs)], rtol=1e-12)
        jp, jr = np.zeros((3, m.nv)), np.zeros((3, m.nv))
        mujoco.mj_jacSite(m, d, jp, jr, site)  # (3, nv): rows are world axes
        assert_close(dyn.jacobian[k], np.concatenate([jp, jr])[:, dofs], rtol=1e-12)
        jdp, jdr = np.zeros((3, m.nv)), np.zeros((3, m.nv))
        mujoco.mj_jacDot(m, d, jdp, jdr, d.site_xpos[site], m.site_bodyid[site])
        assert_close(dyn.jdot_qd[k], np.concatenate([jdp, jdr]) @ d.qvel, rtol=1e-10)
        assert_close(dyn.bias[k], (d.qfrc_bias - d.qfrc_passive)[dofs], rtol=1e-12)
        assert_close(dyn.gravity[k], np.r_[m.opt.gravity, 0, 0, 0], rtol=0)
        moment = np.zeros((m.nu, m.nv))
        mujoco.mju_sparse2dense(moment, d.actuator_moment, d.moment_rownnz, d.moment_rowadr, d.moment_colind)
        assert_close(act.alignment[k], moment[np.ix_(acts, dofs)].T, rtol=1e-12)
        assert_close(points[k], d.site_xpos[site], rtol=1e-12)
        # Bounds: MuJoCo's actuator force at both ends of each input (control, or the muscle's activation).
        ends = []
        for end in (0, 1):
            d.ctrl[:] = [m.actuator_ctrlrange[i, end] for i in range(m.nu)]
            d.act[:] = d.ctrl[m.actuator("muscle").id]
            mujoco.mj_forward(m, d)
            ends.append(np.array(d.actuator_force)[acts])
        lo, hi = np.minimum(*ends), np.maximum(*ends)
        assert_close(act.lower[k], lo, rtol=1e-12)
        assert_close(act.upper[k], hi, rtol=1e-12)
    # Gear counts once: the shoulder motor's moment arm is its gear, its bounds the control range.
    assert_close(act.alignment[:, 0, 0], np.full(4, 3.0), rtol=0)
    assert_close(act.lower[:, 0], np.full(4, -1.0), rtol=0)
    # The coupled motor: gear x ctrlrange = [-10, 10] clipped by forcerange [-3, 4].
    assert_close(act.lower[:, 1], np.full(4, -3.0), rtol=0)
    assert_close(act.upper[:, 1], np.full(4, 4.0), rtol=0)
    # The muscle pulls: its force is at most its passive force, which is <= 0.
    assert np.all(np.asarray(act.upper[:, 2]) <= 0) and np.all(np.asarray(act.lower[:, 2]) < -1)


def test_posture_dependent_alignment_gives_per_posture_c_omp(tiny_arm):
    q = np.array([[-1.0, 0.3], [0.2, 1.4], [1.1, -0.8]])
    dyn, act = tiny_arm.evaluate(q)
    planar = dyn.replace(jacobian=dyn.jacobian[..., :2, :], jdot_qd=dyn.jdot_qd[..., :2], gravity=dyn.gravity[..., :2])
    ime = jaxime.extended_ime_from_dynamics(planar, act)
    a = np.asarray(act.alignment)
    assert np.ptp(a[:, :, 2], axis=0).max() > 1e-3  # the muscle's moment arms change with posture
    expected = []
    for k in range(3):
        one = jaxime.Actuation.create(a[k], lower=np.asarray(act.lower[k]), upper=np.asarray(act.upper[k]))
        expected.append(float(jaxime.compensation_factor(one)))
        single = jaxime.extended_ime_from_dynamics(jax.tree_util.tree_map(lambda x, k=k: x[k], planar), one)
        assert_close(ime.w_m[k], single.w_m, rtol=1e-12)
    assert_close(ime.c_omp, expected, rtol=1e-12)
    assert np.ptp(expected) > 1e-3


def test_batch_shapes_and_single_posture_agree(tiny_arm):
    q = np.random.default_rng(5).uniform(-1, 1, (2, 3, 2))
    dyn, act = tiny_arm.evaluate(q)
    assert dyn.jacobian.shape == (2, 3, 6, 2) and act.alignment.shape == (2, 3, 2, 4) and act.lower.shape == (2, 3, 4)
    one_dyn, one_act = tiny_arm.evaluate(q[1, 2])
    assert one_dyn.mass_matrix.shape == (2, 2)
    assert_close(dyn.mass_matrix[1, 2], one_dyn.mass_matrix, rtol=1e-14)
    assert_close(act.lower[1, 2], one_act.lower, rtol=1e-14)


# ------------------------------------------------------------- bad input


def test_unknown_site_lists_the_valid_ones(tiny_model):
    with pytest.raises(ValueError, match=r"site 'hnd' not found; the model's sites are: origin, via, insertion, hand"):
        MujocoArm.from_model(tiny_model, site="hnd")


def test_unknown_body_and_joint_and_actuator(tiny_model):
    with pytest.raises(ValueError, match=r"body 'arm' not found; .*upper, lower, tip"):
        MujocoArm.from_model(tiny_model, body="arm")
    with pytest.raises(ValueError, match=r"joint 'knee' not found; .*slider, shoulder, elbow, wrist"):
        MujocoArm.from_model(tiny_model, site="hand", joints=["shoulder", "knee"])
    with pytest.raises(ValueError, match=r"actuator 'motor9' not found"):
        MujocoArm.from_model(tiny_model, site="hand", actuators=["motor9"], joints="shoulder,elbow")


def test_joint_that_does_not_move_the_point(tiny_model):
    with pytest.raises(
        ValueError, match=r"joint 'slider' does not move the site 'hand'; the joints that do are: shoulder, elbow"
    ):
        MujocoArm.from_model(tiny_model, site="hand", joints=["slider", "shoulder"])


def test_ball_or_free_joint_in_the_chain_is_named():
    xml = (
        TINY.replace(' range="-2 2"', "")
        .replace('<joint name="shoulder" type="hinge" axis="0 0 1"', '<joint name="shoulder" type="ball"')
        .replace('<motor name="m_shoulder" joint="shoulder" gear="3" ctrlrange="-1 2"/>', "")
        .replace('<fixed name="coupled"><joint joint="shoulder" coef="0.8"/>', '<fixed name="coupled">')
    )
    model = mujoco.MjModel.from_xml_string(xml)
    with pytest.raises(
        ValueError, match=r"joint 'shoulder' \(ball\) moves the site 'hand' but is not supported: name the hinge"
    ):
        MujocoArm.from_model(model, site="hand")
    free = mujoco.MjModel.from_xml_string(
        '<mujoco><worldbody><body name="b"><freejoint name="root"/><geom size=".1"/><site name="s"/></body></worldbody></mujoco>'
    )
    with pytest.raises(ValueError, match=r"joint 'root' \(free\)"):
        MujocoArm.from_model(free, site="s")


def test_no_actuator_on_the_chosen_joints():
    model = mujoco.MjModel.from_xml_string(
        '<mujoco><worldbody><body name="b"><joint name="j" axis="0 0 1"/><geom type="capsule" size=".1" fromto="0 0 0 1 0 0"/><site name="s" pos="1 0 0"/>'
        '</body><body name="c" pos="3 0 0"><joint name="k"/><geom size=".1"/></body></worldbody>'
        '<actuator><motor joint="k" ctrlrange="-1 1"/></actuator></mujoco>'
    )
    with pytest.raises(ValueError, match=r"no actuator acts on the joints j \(the model has 1 actuators\)"):
        MujocoArm.from_model(model, site="s", axes="x")


def test_joint_moved_by_no_actuator_is_named(tiny_model):
    with pytest.raises(ValueError, match=r"joint 'elbow' is moved by none of the actuators"):
        MujocoArm.from_model(tiny_model, site="hand", joints="shoulder,elbow", actuators=["m_shoulder"])


def test_muscle_whose_force_is_unset(tiny_model):
    model = mujoco.MjModel.from_xml_string(TINY)
    model.actuator_acc0[model.actuator("muscle").id] = 0.0  # MuJoCo cannot derive force = -1 from scale
    with pytest.raises(
        ValueError, match=r"muscle 'muscle' has its force unset \(force = -1\) .* set force to its peak isometric force"
    ):
        MujocoArm.from_model(model, site="hand", joints="shoulder,elbow")


def test_muscle_without_length_range():
    xml = TINY.replace(
        '<compiler angle="radian" autolimits="true"/>',
        '<compiler angle="radian" autolimits="true"><lengthrange mode="none"/></compiler>',
    )
    model = mujoco.MjModel.from_xml_string(xml)
    with pytest.raises(ValueError, match=r"muscle 'muscle' has no length range"):
        MujocoArm.from_model(model, site="hand", joints="shoulder,elbow")


def test_actuator_without_bounds():
    xml = TINY.replace(
        '<motor name="m_shoulder" joint="shoulder" gear="3" ctrlrange="-1 2"/>',
        '<motor name="m_shoulder" joint="shoulder" gear="3"/>',
    )
    model = mujoco.MjModel.from_xml_string(xml)
    with pytest.raises(ValueError, match=r"actuator 'm_shoulder' has no bounded force: set ctrlrange"):
        MujocoArm.from_model(model, site="hand", joints="shoulder,elbow")


def test_bad_axes_point_and_postures(tiny_model, tiny_arm):
    with pytest.raises(ValueError, match=r"axes: expected letters from x, y, z"):
        MujocoArm.from_model(tiny_model, site="hand", axes="xw")
    with pytest.raises(ValueError, match=r"site, body: give exactly one end point"):
        MujocoArm.from_model(tiny_model, site="hand", body="upper")
    with pytest.raises(
        ValueError, match=r"q: expected shape \(\.\.\., 2\), the values of the joints shoulder, elbow, got \(3,\)"
    ):
        tiny_arm.evaluate(np.zeros(3))
    with pytest.raises(ValueError, match=r"mjcf: no such file"):
        MujocoArm.from_mjcf("/nonexistent/arm.xml", site="hand")


def test_mujoco_ime_one_call(planar_case):
    path, arm, act, _ = planar_case
    ime = mujoco_ime(path, jnp.array([0.4, 1.1]), site="end")
    assert_close(ime.w_m, jaxime.extended_ime(arm, act, jnp.array([0.4, 1.1])).w_m, rtol=1e-9)


# ------------------------------------------ models written by others (optional)


def _packaged(name):
    from jaxime.figures._models import packaged_model

    importlib.import_module("myo_sim" if name.startswith("myo") else "gymnasium")
    return packaged_model(name)


@pytest.mark.models
def test_myofinger_3d_force_polytope_is_pycapacitys():
    """A musculoskeletal model in 3-D: myo-sim's index finger (4 joints, 5 muscles, moment arms that
    change with posture), fingertip force at rest under gravity and passive forces, the min-norm set
    ``{F : J^T F + h in A [F_min, F_max]}`` (case (c), N = 4, M = 5) against pycapacity's
    ``human.force_polytope`` of the same J, moment arms, bounds and bias."""
    hull = importlib.import_module("scipy.spatial").ConvexHull
    human = importlib.import_module("pycapacity.human")
    arm = MujocoArm.from_mjcf(_packaged("myofinger"), site="IFtip", axes="xyz")
    assert arm.actuators == ("extn", "adabR", "adabL", "mflx", "dflx")
    q = np.array([[0.0, 0.5, 0.6, 0.4], [0.1, 0.9, 0.8, 0.5], [-0.1, 0.3, 1.0, 0.8]])
    dyn, act = arm.evaluate(q)
    poly = jaxime.force_polytope_from_dynamics(dyn, act)
    for k in range(len(q)):
        J, A, lo, hi, h = (np.asarray(x[k]) for x in (dyn.jacobian, act.alignment, act.lower, act.upper, dyn.bias))
        ours = np.asarray(poly.vertices[k])[np.asarray(poly.vertex_mask[k])]
        theirs = np.asarray(human.force_polytope(J, A, lo, hi, 1e-9, torque_bias=h).vertices, float).T
        d = np.linalg.norm(ours[:, None] - theirs[None], axis=-1)
        scale = np.max(np.abs(theirs))
        assert d.min(1).max() <= 1e-9 * scale and d.min(0).max() <= 1e-9 * scale  # the same vertex set
        assert hull(ours).volume == pytest.approx(hull(theirs).volume, rel=1e-9)


@pytest.mark.models
def test_reacher_matches_c_engine_and_pycapacity():
    arm = MujocoArm.from_mjcf(_packaged("reacher"), body="fingertip", axes="xy")
    assert arm.joints == ("joint0", "joint1")  # not the target's slide joints
    q = np.array([[0.1, 0.5], [1.0, -2.0], [-2.0, 2.6]])
    dyn, act = arm.evaluate(q)
    m = arm.model
    body = m.body("fingertip").id
    for k in range(3):
        d = _c_engine(m, arm, q[k], np.zeros(2))
        jp = np.zeros((3, m.nv))
        mujoco.mj_jacBody(m, d, jp, None, body)
        assert_close(dyn.jacobian[k], jp[:2, :2], rtol=1e-12)
    assert_close(act.alignment, np.broadcast_to(200 * np.eye(2), (3, 2, 2)), rtol=0)  # gear 200, |ctrl| <= 1
    pycapacity = importlib.import_module("pycapacity.robot")
    ime = jaxime.extended_ime_from_dynamics(dyn, act)
    poly = jaxime.force_polytope_from_dynamics(dyn, act)
    from jaxime.figures import polygon_deviation

    for k in range(3):
        J = np.asarray(dyn.jacobian[k])
        ell = pycapacity.force_ellipsoid(J, np.full(2, 200.0))
        assert_close(np.sort(ell.radii), np.sort(1 / np.asarray(ime.sigma[k])), rtol=1e-10)
        theirs = pycapacity.force_polytope(J, np.full(2, 200.0), np.full(2, -200.0)).vertices.T
        assert polygon_deviation(np.asarray(poly.vertices[k]), theirs) < 1e-10


@pytest.mark.models
@pytest.mark.slow
def test_myoelbow_matches_c_engine_and_pycapacity():
    arm = MujocoArm.from_mjcf(_packaged("myoelbow"), site="wrist", axes="xyz")
    assert arm.joints == ("r_shoulder_elev", "r_elbow_flex")
    assert arm.actuators == ("TRIlong", "TRIlat", "TRImed", "BIClong", "BICshort", "BRA")
    q = np.array([[0.0, 0.4], [0.6, 1.2], [1.2, 2.0]])
    qd = np.array([[0.3, -0.5], [0.0, 0.0], [-1.0, 0.7]])
    dyn, act = arm.evaluate(q, qd)
    m = arm.model
    site = m.site("wrist").id
    for k in range(3):
        d = _c_engine(m, arm, q[k], qd[k])
        jp = np.zeros((3, m.nv))
        mujoco.mj_jacSite(m, d, jp, None, site)
        assert_close(dyn.jacobian[k], jp, rtol=1e-12)
        assert_close(dyn.bias[k], d.qfrc_bias - d.qfrc_passive, rtol=1e-12)
        moment = np.zeros((m.nu, m.nv))
        mujoco.mju_sparse2dense(moment, d.actuator_moment, d.moment_rownnz, d.moment_rowadr, d.moment_colind)
        assert_close(act.alignment[k], moment.T, rtol=1e-12)
        for act_value, bound in ((1.0, act.lower[k]), (m.actuator_ctrlrange[0, 0], act.upper[k])):
            d.act[:] = act_value
            mujoco.mj_forward(m, d)
            assert_close(bound, d.actuator_force, rtol=1e-11)
    a = np.asarray(act.alignment)
    # TRIlong, BIClong, BICshort span both joints; TRIlat, TRImed, BRA only the elbow.
    assert np.all(np.abs(a[:, 0, [0, 3, 4]]) > 1e-3) and np.all(np.abs(a[:, 0, [1, 2, 5]]) < 1e-12)
    human = importlib.import_module("pycapacity.human")
    from jaxime.figures import polygon_deviation

    # A handle fixed at the wrist, at rest, in the arm's plane (world y and z; its normal is near world x).
    static, act0 = arm.evaluate(q)
    planar = static.replace(
        jacobian=static.jacobian[..., 1:, :], jdot_qd=static.jdot_qd[..., 1:], gravity=0 * static.gravity[..., 1:]
    )
    poly = jaxime.force_polytope_from_dynamics(planar, act0)
    for k in range(3):
        J, A = np.asarray(planar.jacobian[k]), np.asarray(act0.alignment[k])
        lo, hi = np.asarray(act0.lower[k]), np.asarray(act0.upper[k])
        # pycapacity subtracts its torque_bias: J^T f = A F - h.
        theirs = human.force_polytope(J, A, lo, hi, 1e-6, torque_bias=np.asarray(planar.bias[k])).vertices.T
        assert polygon_deviation(np.asarray(poly.vertices[k])[: int(poly.count[k])], theirs) < 1e-9
