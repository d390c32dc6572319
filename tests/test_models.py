"""Robot models: URDF loading, the pure-JAX chain (ChainArm), the MJX compatibility module, and the
side-by-side with pinocchio and pycapacity on the robots of ``example-robot-data``.

References: MuJoCo's C engine (``mj_jac``, ``mj_jacDot``, ``mj_fullM``, ``qfrc_bias``, ``efc_force``)
and pinocchio (``computeJointJacobians``, ``crba``, ``nonLinearEffects``). The sections that need
the optional packages (``jaxime[robots]``: example-robot-data and pin; ``jaxime[peers]``:
pycapacity) skip without them; mujoco is a hard dependency and is never skipped.
"""

import importlib

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
import pytest

import jaxime
from jaxime.models import ChainArm, MujocoArm, load_model, load_urdf, mjx_compat

ALL_AXES = "xyzrxryrz"


def rel(a, b):
    """``max |a - b| / max |b|``: the relative difference the tables report."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    return float(np.max(np.abs(a - b)) / max(np.max(np.abs(b)), 1e-300))


# ----------------------------------------------------------------------------- a URDF of our own

_LINK = """  <link name="{name}">
    <inertial>
      <origin xyz="{com}" rpy="{rpy}"/>
      <mass value="{mass}"/>
      <inertia ixx="{i[0]}" ixy="{i[1]}" ixz="{i[2]}" iyy="{i[3]}" iyz="{i[4]}" izz="{i[5]}"/>
    </inertial>
    <visual><geometry><mesh filename="package://toy/meshes/{name}.dae"/></geometry></visual>
    <collision><geometry><mesh filename="package://toy/meshes/{name}.stl"/></geometry></collision>
  </link>
"""

_JOINT = """  <joint name="{name}" type="{type}">
    <parent link="{parent}"/><child link="{child}"/>
    <origin xyz="{xyz}" rpy="{rpy}"/>
    <axis xyz="{axis}"/>{limit}{mimic}
  </joint>
"""


def toy_urdf(path, *, no_effort=None, only_fixed=False, mimic=False):
    """A spatial arm with every feature a URDF chain meets, written to ``path``.

    base (no inertial) -fixed, tilted-> plate -j1 revolute-> l1 -j2 revolute, tilted non-unit axis->
    l2 -slide prismatic-> l3 -wrist continuous-> l4 -fixed-> tool; and off the path: l2 -thumb-> finger,
    l4 -flap-> flap. Inertias are full tensors in tilted inertial frames; meshes that do not exist.
    """
    links = [
        ("plate", "0.01 0 0.02", "0 0 0", 2.0, (0.02, 0, 0, 0.02, 0, 0.03)),
        ("l1", "0.02 -0.01 0.09", "0.2 -0.1 0.3", 3.1, (0.031, 0.002, -0.001, 0.027, 0.003, 0.012)),
        ("l2", "0.12 0.01 0.03", "-0.4 0.25 0.1", 2.2, (0.011, -0.001, 0.002, 0.024, 0.0015, 0.022)),
        ("l3", "0.05 0.0 -0.02", "0 0.3 0", 1.3, (0.004, 0.0005, 0, 0.006, -0.0003, 0.005)),
        ("l4", "0.0 0.03 0.04", "0.1 0 -0.2", 0.8, (0.002, 0, 0.0002, 0.0021, 0, 0.0011)),
        ("tool", "0 0 0.03", "0 0 0", 0.25, (0.0004, 0, 0, 0.0004, 0, 0.0002)),
        ("finger", "0.02 0 0", "0 0 0.5", 0.15, (0.0001, 0, 0, 0.0002, 0, 0.0002)),
        ("flap", "0 0.01 0.01", "0.3 0 0", 0.1, (0.0001, 0, 0, 0.0001, 0, 0.00005)),
    ]
    revolute = "fixed" if only_fixed else "revolute"

    def limit(effort, lower=None, upper=None, name=""):
        if only_fixed:
            return ""
        bits = [] if name == no_effort else [f'effort="{effort}"']
        if lower is not None:
            bits += [f'lower="{lower}"', f'upper="{upper}"']
        return f'\n    <limit {" ".join(bits)} velocity="2"/>'

    joints = [
        ("mount", "fixed", "base", "plate", "0.1 -0.05 0.2", "0.3 -0.2 0.5", "0 0 1", ""),
        ("j1", revolute, "plate", "l1", "0 0 0.1", "0 0 0.4", "0 0 1", limit(40, -2.9, 2.9, "j1")),
        ("j2", revolute, "l1", "l2", "0.05 0 0.2", "1.2 0.1 -0.3", "0 1 1", limit(30, -1.5, 1.5, "j2")),
        (
            "slide",
            "fixed" if only_fixed else "prismatic",
            "l2",
            "l3",
            "0.3 0 0",
            "0 0 0",
            "1 0 0.5",
            limit(100, -0.1, 0.2, "slide"),
        ),
        (
            "wrist",
            "fixed" if only_fixed else "continuous",
            "l3",
            "l4",
            "0 0.1 0.05",
            "0.5 0.7 0.1",
            "0 0 1",
            limit(8, name="wrist"),
        ),
        ("tool_joint", "fixed", "l4", "tool", "0 0 0.12", "0.1 0 0.2", "1 0 0", ""),
        ("thumb", revolute, "l2", "finger", "0.1 0.05 0", "0 0 0", "1 0 0", limit(5, -0.3, 0.6, "thumb")),
        ("flap", revolute, "l4", "flap", "0.02 0 0.05", "0 0.2 0", "0 1 0", limit(3, -1, 1, "flap")),
    ]
    text = '<?xml version="1.0"?>\n<robot name="toy">\n  <link name="base"/>\n'
    for name, com, rpy, mass, i in links:
        text += _LINK.format(name=name, com=com, rpy=rpy, mass=mass, i=i)
    for name, kind, parent, child, xyz, rpy, axis, lim in joints:
        follow = '\n    <mimic joint="wrist" multiplier="-0.5" offset="0.1"/>' if mimic and name == "flap" else ""
        text += _JOINT.format(
            name=name, type=kind, parent=parent, child=child, xyz=xyz, rpy=rpy, axis=axis, limit=lim, mimic=follow
        )
    path.write_text(text + "</robot>\n")
    return str(path)


@pytest.fixture(scope="module")
def toy(tmp_path_factory):
    return toy_urdf(tmp_path_factory.mktemp("urdf") / "toy.urdf")


TOY_PATH_JOINTS = ("j1", "j2", "slide", "wrist")
TOY_POINT = (0.01, -0.02, 0.05)


@pytest.fixture(scope="module")
def toy_arm(toy):
    return ChainArm.from_urdf(toy, link="tool", point=TOY_POINT, axes=ALL_AXES)


def random_state(arm, rng, count, speed=2.0):
    lo, hi = arm.joint_ranges.T
    return rng.uniform(lo, hi, (count, arm.n_joints)), speed * rng.normal(size=(count, arm.n_joints))


def c_engine(model, site, point, q, qd):
    """``(J (6, nv), Jd qd (6,), M, h = qfrc_bias)`` at ``(q, qd)`` from MuJoCo's C engine."""
    d = mujoco.MjData(model)
    d.qpos[:], d.qvel[:] = q, qd
    mujoco.mj_forward(model, d)
    sid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, site)
    body = int(model.site_bodyid[sid])
    x = d.site_xpos[sid] + d.site_xmat[sid].reshape(3, 3) @ np.asarray(point, float)
    jp, jr, jdp, jdr = (np.zeros((3, model.nv)) for _ in range(4))
    mujoco.mj_jac(model, d, jp, jr, x, body)  # (3, nv): rows are world x, y, z
    mujoco.mj_jacDot(model, d, jdp, jdr, x, body)
    mass = np.zeros((model.nv, model.nv))
    mujoco.mj_fullM(model, d, mass)
    return np.r_[jp, jr], np.r_[jdp, jdr] @ qd, mass, np.array(d.qfrc_bias)


def assert_matches_c_engine(arm, model, site, point, rng, count=4, tol=1e-12):
    q, qd = random_state(arm, rng, count)
    dyn = arm.dynamics(q, qd)
    for b in range(count):
        jac, jdqd, mass, bias = c_engine(model, site, point, q[b], qd[b])
        assert rel(dyn.jacobian[b], jac) < tol
        assert rel(dyn.jdot_qd[b], jdqd) < tol
        assert rel(dyn.mass_matrix[b], mass) < tol
        assert rel(dyn.bias[b], bias) < tol


# ----------------------------------------------------------------------------- loading URDF


def test_load_model_reads_urdf_with_one_motor_per_actuated_joint(toy):
    model = load_model(toy)
    assert isinstance(model, mujoco.MjModel) and model.ngeom == 0  # meshes dropped by default
    names = [model.actuator(i).name for i in range(model.nu)]
    assert sorted(names) == ["flap", "j1", "j2", "slide", "thumb", "wrist"]  # in MuJoCo's depth-first order
    np.testing.assert_array_equal(model.actuator_forcerange[names.index("wrist")], [-8, 8])
    arm_only = load_model(toy, joints=list(TOY_PATH_JOINTS))
    assert arm_only.nv == arm_only.nu == 4


def test_mujoco_arm_reads_a_urdf_path_as_readily_as_mjcf(toy):
    """``from_model`` keeps every actuated joint (the others held at qpos0); ``from_urdf`` locks them out."""
    held = MujocoArm.from_model(toy, site="tool", axes="xyz")
    locked = MujocoArm.from_urdf(toy, site="tool")
    assert held.joints == locked.joints == TOY_PATH_JOINTS
    assert held.model.nv == 6 and locked.model.nv == 4
    assert locked.axes == ("x", "y", "z")
    np.testing.assert_array_equal(locked.input_upper, [40, 30, 100, 8])


def test_load_model_refuses_urdf_options_for_mjcf(tmp_path):
    path = tmp_path / "m.xml"
    path.write_text('<mujoco><worldbody><body><joint/><geom size="0.1"/></body></worldbody></mujoco>')
    with pytest.raises(TypeError, match="joints apply to a URDF"):
        load_model(str(path), joints=["a"])


def test_urdf_without_actuated_joints_is_refused_by_every_entry(tmp_path):
    path = toy_urdf(tmp_path / "fixed.urdf", only_fixed=True)
    for build in (
        lambda: load_model(path),
        lambda: ChainArm.from_urdf(path, link="tool"),
        lambda: MujocoArm.from_urdf(path, site="tool"),
    ):
        with pytest.raises(ValueError, match="has no actuated joint.*fixed"):
            build()


def test_joint_without_effort_limit_is_named_with_the_remedy(tmp_path):
    path = toy_urdf(tmp_path / "noeffort.urdf", no_effort="wrist")
    for build in (
        lambda: ChainArm.from_urdf(path, link="tool"),
        lambda: MujocoArm.from_urdf(path, site="tool"),
        lambda: load_model(path),
    ):
        with pytest.raises(
            ValueError, match=r"'wrist' has no <limit effort=\.\.\.>.*efforts=\{'wrist': value\}.*default_effort"
        ):
            build()
    arm = ChainArm.from_urdf(path, link="tool", default_effort=6.0)
    np.testing.assert_array_equal(arm.effort, [40, 30, 100, 6])
    arm = ChainArm.from_urdf(path, link="tool", efforts={"wrist": 7.0, "j1": 41.0})
    np.testing.assert_array_equal(arm.effort, [41, 30, 100, 7])


def test_unknown_link_lists_the_links(toy):
    for build in (
        lambda: ChainArm.from_urdf(toy, link="hand"),
        lambda: MujocoArm.from_urdf(toy, site="hand"),
        lambda: MujocoArm.from_urdf(toy, body="hand"),
    ):
        with pytest.raises(ValueError, match=r"link 'hand' not found; the URDF's links are: 'base', 'plate', 'l1'"):
            build()


def test_joint_off_the_path_and_mimic_leader_are_refused(toy, tmp_path):
    with pytest.raises(ValueError, match=r"'thumb' does not move link 'tool'; .* 'j1', 'j2', 'slide', 'wrist'"):
        ChainArm.from_urdf(toy, link="tool", joints=["j1", "thumb"])
    with pytest.raises(ValueError, match=r"no joint 'elbow' in the URDF"):
        ChainArm.from_urdf(toy, link="tool", joints=["elbow"])
    mimic = toy_urdf(tmp_path / "mimic.urdf", mimic=True)
    with pytest.raises(ValueError, match=r"'wrist' drives the mimic joint 'flap'"):
        ChainArm.from_urdf(mimic, link="tool")
    with pytest.raises(ValueError, match=r"outside its URDF limits.*locked="):
        ChainArm.from_urdf(toy, link="tool", joints=["j1", "j2", "wrist"], locked={"slide": 0.5})


def test_q_of_the_wrong_length_is_named(toy, toy_arm):
    with pytest.raises(
        ValueError, match=r"q: expected shape \(\.\.\., 4\), the values of the joints j1, j2, slide, wrist"
    ):
        toy_arm.dynamics(np.zeros(3))
    with pytest.raises(ValueError, match=r"qd: expected shape \(\.\.\., 4\)"):
        toy_arm.dynamics(np.zeros(4), np.zeros(5))
    arm = MujocoArm.from_urdf(toy, site="tool")  # MJX copies the model; nothing is compiled before the check
    with pytest.raises(
        ValueError, match=r"q: expected shape \(\.\.\., 4\), the values of the joints j1, j2, slide, wrist"
    ):
        arm.evaluate(np.zeros(6))


# ----------------------------------------------------------------------------- ChainArm on our URDF


def test_chain_matches_c_engine_on_a_spatial_urdf(toy, toy_arm, rng):
    """Tilted origins, a non-unit axis, a prismatic and a continuous joint, fused fixed links, locked branches."""
    assert toy_arm.joints == TOY_PATH_JOINTS
    assert toy_arm.kinds == ("revolute", "revolute", "prismatic", "revolute")
    model = load_urdf(toy, joints=list(TOY_PATH_JOINTS))
    assert_matches_c_engine(toy_arm, model, "tool", TOY_POINT, rng)


def test_chain_with_locked_joints_matches_c_engine(toy, rng):
    kw = {"joints": ["wrist", "j1", "slide"], "locked": {"j2": 0.7, "thumb": -0.2, "flap": 0.4}}
    arm = ChainArm.from_urdf(toy, link="tool", point=TOY_POINT, axes=ALL_AXES, **kw)
    assert arm.joints == ("j1", "slide", "wrist")  # base to tip, whatever the order given
    assert_matches_c_engine(arm, load_urdf(toy, **kw), "tool", TOY_POINT, rng)


def test_chain_gravity_task_frame_and_actuation(toy, toy_arm, rng):
    q, _ = random_state(toy_arm, rng, 4)
    rot = np.linalg.qr(rng.normal(size=(3, 3)))[0]
    rot *= np.sign(np.linalg.det(rot))
    turned = ChainArm.from_urdf(toy, link="tool", point=TOY_POINT, axes=ALL_AXES, frame=rot, gravity=(0, 1.0, -3.0))
    base, dyn = toy_arm.dynamics(q), turned.dynamics(q)
    for rows in (slice(0, 3), slice(3, 6)):
        np.testing.assert_allclose(dyn.jacobian[:, rows], rot @ base.jacobian[:, rows], rtol=0, atol=1e-14)
    np.testing.assert_allclose(dyn.gravity, np.broadcast_to(np.r_[rot @ [0, 1.0, -3.0], 0, 0, 0], (4, 6)), atol=1e-15)
    np.testing.assert_allclose(base.gravity, np.broadcast_to([0, 0, -9.81, 0, 0, 0], (4, 6)))
    act = toy_arm.actuation()
    ref = jaxime.Actuation.create(np.eye(4), [40.0, 30.0, 100.0, 8.0])
    for a, b in zip((act.alignment, act.lower, act.upper), (ref.alignment, ref.lower, ref.upper), strict=False):
        np.testing.assert_array_equal(a, b)
    assert act.names == TOY_PATH_JOINTS and toy_arm.actuation(q).lower.shape == (4, 4)


@pytest.mark.parametrize("q_batch, qd_batch", [((), ()), ((1,), ()), ((2, 1), (2,))])
def test_chain_batches_broadcast_like_single_postures(toy_arm, rng, q_batch, qd_batch):
    q = rng.uniform(-1, 1, q_batch + (4,))
    qd = rng.normal(size=qd_batch + (4,))
    dyn = toy_arm.dynamics(q, qd)
    shape = np.broadcast_shapes(q.shape, qd.shape)
    assert dyn.jacobian.shape == shape[:-1] + (6, 4) and dyn.mass_matrix.shape == shape[:-1] + (4, 4)
    qb, qdb = np.broadcast_to(q, shape).reshape(-1, 4), np.broadcast_to(qd, shape).reshape(-1, 4)
    flat = jax.tree_util.tree_map(lambda x: x.reshape((-1,) + x.shape[len(shape) - 1 :]), dyn)
    for i in range(len(qb)):
        one = toy_arm.dynamics(qb[i], qdb[i])
        for a, b in zip(jax.tree_util.tree_leaves(flat), jax.tree_util.tree_leaves(one), strict=False):
            np.testing.assert_allclose(a[i], b, rtol=1e-13, atol=1e-13)


def test_chain_velocity_terms_are_derivatives(toy_arm, rng):
    """``Jd qd`` is d/dt (J qd) along the motion; ``C qd`` is ``h(q, qd) - h(q, 0)``, quadratic in ``qd``."""
    q, qd = random_state(toy_arm, rng, 1)
    q, qd = q[0], qd[0]
    eps = 1e-6
    jac = lambda x: np.asarray(toy_arm.dynamics(x).jacobian)
    central = (jac(q + eps * qd) - jac(q - eps * qd)) @ qd / (2 * eps)
    assert rel(toy_arm.dynamics(q, qd).jdot_qd, central) < 1e-8
    h0, h1, h2 = (np.asarray(toy_arm.dynamics(q, s * qd).bias) for s in (0.0, 1.0, 2.0))
    assert rel(h2 - h0, 4 * (h1 - h0)) < 1e-12


def test_chain_gradients_match_central_differences(toy_arm, rng):
    """Reverse mode through the chain (and through its forward-mode velocity terms) against central differences."""
    q, qd = random_state(toy_arm, rng, 1)
    w = rng.normal(size=(3,))

    def objective(x):
        dyn = toy_arm.dynamics(x, qd[0])
        return jnp.sum(dyn.mass_matrix) * w[0] + jnp.sum(dyn.bias) * w[1] + jnp.sum(dyn.jacobian**2) * w[2]

    grad = np.asarray(jax.jit(jax.grad(objective))(jnp.asarray(q[0])))
    eps, steps = 1e-5, np.eye(4)
    central = [(objective(q[0] + eps * e) - objective(q[0] - eps * e)) / (2 * eps) for e in steps]
    np.testing.assert_allclose(grad, central, rtol=1e-7, atol=1e-7 * np.max(np.abs(grad)))


def test_chain_float32_keeps_its_dtype_and_nan_stays_nan(toy, toy_arm, rng):
    arm32 = ChainArm.from_urdf(toy, link="tool", point=TOY_POINT, axes=ALL_AXES, dtype=jnp.float32)
    q, qd = random_state(toy_arm, rng, 4)
    q[1, 0] = np.nan
    d32, d64 = arm32.dynamics(q.astype(np.float32), qd.astype(np.float32)), toy_arm.dynamics(q, qd)
    assert {x.dtype for x in jax.tree_util.tree_leaves(d32)} == {jnp.dtype("float32")}
    for a, b in zip(jax.tree_util.tree_leaves(d32), jax.tree_util.tree_leaves(d64), strict=False):
        assert rel(a[0], b[0]) < 1e-5
    # A NaN in j1 reaches every entry that depends on it: all of J's position rows, M, h (the first
    # joint's own axis, J's first rotational column, does not depend on any q).
    for d in (d32, d64):
        for x in (d.jacobian[1, :3], d.mass_matrix[1], d.bias[1], d.jdot_qd[1, :3]):
            assert np.all(np.isnan(np.asarray(x)))
        assert np.all(np.isfinite(np.asarray(d.jacobian[1, 3:, 0])))


def test_chain_and_mujoco_arm_give_the_same_dynamics(toy, toy_arm, rng):
    """The fast variant of the Panda comparison below: the same URDF through MJX and through the chain."""
    mj = MujocoArm.from_urdf(toy, site="tool", point=TOY_POINT, axes=ALL_AXES)
    assert mj.joints == toy_arm.joints and mj.actuators == toy_arm.actuators
    q, qd = random_state(toy_arm, rng, 4)
    (dm, am), (dc, ac) = mj.evaluate(q, qd), toy_arm.evaluate(q, qd)
    for name in ("jacobian", "jdot_qd", "mass_matrix", "bias", "gravity"):
        assert rel(getattr(dc, name), getattr(dm, name)) < 1e-12, name
    for name in ("alignment", "lower", "upper"):
        np.testing.assert_array_equal(getattr(ac, name), getattr(am, name))


# ----------------------------------------------------------------------------- the MJX compatibility module

_COMPAT_MJCF = """
<mujoco>
  <option gravity="0 0 -9.81" tolerance="1e-14" iterations="200" ls_iterations="50"><flag contact="disable"/></option>
  <worldbody>
    <body name="b1" pos="0 0 0.1">
      <joint name="h1" axis="0 0 1"/>
      <geom type="capsule" fromto="0 0 0 0.3 0 0" size="0.03" mass="1"/>
      <body name="b2" pos="0.3 0 0">
        <joint name="h2" axis="0 1 0"/>
        <geom type="capsule" fromto="0 0 0 0.25 0 0.05" size="0.025" mass="0.7"/>
        <body name="b3" pos="0.25 0 0.05">
          <joint name="h3" axis="1 0 0.3"/>
          <geom type="sphere" size="0.04" mass="0.3" pos="0.05 0.02 0"/>
          <site name="tip" pos="0.1 0.03 -0.02"/>
        </body>
      </body>
    </body>
  </worldbody>
  <tendon><fixed name="t23"><joint joint="h2" coef="0.04"/><joint joint="h3" coef="-0.02"/></fixed></tendon>
  <equality><connect name="hold" body1="b3" anchor="0.1 0.03 -0.02"/></equality>
  <actuator>
    <motor joint="h1" gear="2" ctrlrange="-1 1"/>
    <motor tendon="t23" gear="3" ctrlrange="-1 1"/>
    <motor joint="h3" gear="0.5" ctrlrange="-1 1"/>
  </actuator>
</mujoco>
"""


def test_mjx_compat_matches_the_c_engine(rng):
    """``jac_dot``, ``actuator_moment`` and ``efc_force`` are MJX internals: an MJX release that moves them fails here."""
    model = mujoco.MjModel.from_xml_string(_COMPAT_MJCF)
    mjx = mjx_compat.mjx()
    mx = mjx.put_model(model)
    sid, body = model.site("tip").id, int(model.site_bodyid[model.site("tip").id])

    @jax.jit
    def evaluate(qpos, qvel, ctrl):
        with jax.numpy_dtype_promotion("standard"):
            d = mjx.forward(mx, mjx.make_data(mx).replace(qpos=qpos, qvel=qvel, ctrl=ctrl))
            jp, jr = mjx_compat.jac_dot(mx, d, d.site_xpos[sid], body)
        return jp, jr, mjx_compat.actuator_moment(d), mjx_compat.efc_force(d)

    for qvel in (rng.normal(size=3), np.zeros(3)):
        qpos, ctrl = rng.uniform(-1, 1, 3), rng.uniform(-1, 1, 3)
        jp, jr, moment, force = evaluate(qpos, qvel, ctrl)
        d = mujoco.MjData(model)
        d.qpos[:], d.qvel[:], d.ctrl[:] = qpos, qvel, ctrl
        mujoco.mj_forward(model, d)
        ref_p, ref_r = np.zeros((3, 3)), np.zeros((3, 3))
        mujoco.mj_jacDot(model, d, ref_p, ref_r, d.site_xpos[sid], body)
        assert jp.shape == jr.shape == (model.nv, 3)  # the transpose of mj_jacDot's
        if qvel.any():
            assert rel(jp, ref_p.T) < 1e-12 and rel(jr, ref_r.T) < 1e-12
        dense = np.zeros((model.nu, model.nv))
        mujoco.mju_sparse2dense(dense, d.actuator_moment, d.moment_rownnz, d.moment_rowadr, d.moment_colind)
        assert moment.shape == (model.nu, model.nv) and rel(moment, dense) < 1e-12
        assert dense[1, 0] == 0 and dense[1, 1] == pytest.approx(0.12)  # the tendon actuator: gear x coef
        assert d.nefc == 3 and force.shape == (3,)
        if not qvel.any():
            # At rest both engines solve the same problem: they agree to rounding. (Moving, MJX's reference
            # acceleration of a connect constraint differs from the C engine's by ~1e-3 relative, in its
            # velocity term: a modelling difference of MJX's, not of this module.)
            assert rel(force, d.efc_force) < 1e-10


# ----------------------------------------------------------------------------- example-robot-data and pinocchio

ROBOTS = {
    "panda": "panda_hand_tcp",
    "ur5": "tool0",
    "kinova": "j2s6s200_end_effector",
}


def robot_urdf(name):
    """The robot's URDF from the optional ``example-robot-data`` (``jaxime[robots]``), or a skip."""
    try:
        return str(jaxime.models.example_robot(name))
    except ImportError as e:
        pytest.skip(str(e))


def test_example_robot_finds_urdfs_and_names_the_choices():
    path = robot_urdf("panda")
    assert path.endswith("panda_description/urdf/panda.urdf")
    assert jaxime.models.example_robot("ur5_robot") == jaxime.models.example_robot("ur5")
    with pytest.raises(ValueError, match="short names: kinova, panda, .*file stems: .*ur5_robot"):
        jaxime.models.example_robot("no-such-robot")


@pytest.fixture(scope="module")
def robot_chains():
    cache = {}

    def get(name):
        if name not in cache:
            cache[name] = ChainArm.from_urdf(robot_urdf(name), link=ROBOTS[name], axes=ALL_AXES)
        return cache[name]

    return get


def pin_model(pin, path, kept, locked=None):
    """pinocchio's model of ``path`` with every joint but ``kept`` locked (``buildReducedModel``)."""
    model = pin.buildModelFromUrdf(path)
    q0 = pin.neutral(model)
    lock = []
    for name in model.names[1:]:
        if name not in kept:
            jid = model.getJointId(name)
            lock.append(jid)
            q0[model.idx_qs[jid]] = (locked or {}).get(name, 0.0)
    return pin.buildReducedModel(model, lock, q0) if lock else model


def pin_configuration(model, q):
    """pinocchio's q: continuous joints (``JointModelRUBZ``) take ``(cos, sin)``."""
    parts = []
    for joint, x in zip(model.joints[1:], q, strict=False):
        parts.append([np.cos(x), np.sin(x)] if joint.nq == 2 else [x])
    return np.concatenate(parts)


def pin_dynamics(pin, model, frame, q, qd):
    """``(J (6, N) LOCAL_WORLD_ALIGNED, Jd qd (6,), M, h, g)`` from pinocchio."""
    data = model.createData()
    qp = pin_configuration(model, q)
    pin.computeJointJacobians(model, data, qp)
    pin.framesForwardKinematics(model, data, qp)
    fid = model.getFrameId(frame)
    jac = pin.getFrameJacobian(model, data, fid, pin.LOCAL_WORLD_ALIGNED)
    mass = pin.crba(model, data, qp)
    bias = pin.nonLinearEffects(model, data, qp, qd)
    gravity = pin.computeGeneralizedGravity(model, data, qp)
    pin.forwardKinematics(model, data, qp, qd, np.zeros(model.nv))
    acc = pin.getFrameClassicalAcceleration(model, data, fid, pin.LOCAL_WORLD_ALIGNED)
    return jac, np.r_[acc.linear, acc.angular], mass, bias, gravity


@pytest.mark.parametrize("name", sorted(ROBOTS))
def test_chain_matches_pinocchio(name, robot_chains, rng):
    pin = pytest.importorskip("pinocchio")
    arm = robot_chains(name)
    model = pin_model(pin, robot_urdf(name), arm.joints)
    assert tuple(model.names[1:]) == arm.joints
    q, qd = random_state(arm, rng, 4)
    dyn, rest = arm.dynamics(q, qd), arm.dynamics(q)
    for b in range(len(q)):
        jac, jdqd, mass, bias, gravity = pin_dynamics(pin, model, ROBOTS[name], q[b], qd[b])
        assert rel(dyn.jacobian[b], jac) < 1e-12
        assert rel(dyn.jdot_qd[b], jdqd) < 1e-12
        assert rel(dyn.mass_matrix[b], mass) < 1e-12
        assert rel(dyn.bias[b], bias) < 1e-12
        assert rel(rest.bias[b], gravity) < 1e-12


@pytest.mark.parametrize("name", sorted(ROBOTS))
def test_chain_matches_c_engine_on_example_robots(name, robot_chains, rng):
    arm = robot_chains(name)
    model = load_urdf(robot_urdf(name), joints=list(arm.joints))
    assert_matches_c_engine(arm, model, ROBOTS[name], (0, 0, 0), rng)


@pytest.mark.slow  # one more chain to compile; the toy arm's locked joints are checked against MuJoCo above
def test_chain_with_locked_panda_joints_matches_pinocchio_reduced_model(rng):
    pin = pytest.importorskip("pinocchio")
    path = robot_urdf("panda")
    locked = {"panda_joint7": 0.5, "panda_finger_joint1": 0.02}
    arm = ChainArm.from_urdf(
        path,
        link="panda_leftfinger",
        point=(0, 0.01, 0.04),
        axes="xyz",
        joints=[f"panda_joint{i}" for i in range(1, 7)],
        locked=locked,
    )
    model = pin_model(pin, path, arm.joints, dict(locked, panda_finger_joint2=0.02))
    q, qd = random_state(arm, rng, 3)
    dyn = arm.dynamics(q, qd)
    for b in range(len(q)):
        data = model.createData()
        fid = model.getFrameId("panda_leftfinger")
        pin.framesForwardKinematics(model, data, q[b])
        placement = data.oMf[fid]
        # The end point is off the frame: J = Jv + [w]x^T (R p), from the frame's 6-row Jacobian.
        pin.computeJointJacobians(model, data, q[b])
        frame_jac = pin.getFrameJacobian(model, data, fid, pin.LOCAL_WORLD_ALIGNED)
        lever = placement.rotation @ np.array([0, 0.01, 0.04])
        jac = frame_jac[:3] - np.cross(lever, frame_jac[3:].T).T
        assert rel(dyn.jacobian[b], jac) < 1e-12
        assert rel(dyn.mass_matrix[b], pin.crba(model, data, q[b])) < 1e-12
        assert rel(dyn.bias[b], pin.nonLinearEffects(model, data, q[b], qd[b])) < 1e-12


# ----------------------------------------------------------------------------- side by side with pycapacity (issue 13, item 4)
#
# The Panda at random postures under gravity, A = I, |tau| <= the URDF's efforts, the end point held
# (inv_mass = 0), the min-norm reading: pycapacity's force_polytope(J, t_max, t_min, t_bias) is the set
# {F : t_min <= J^T F + t_bias <= t_max}, ours {F : Q F + b in Z} with Q = J^T and b = the gravity
# torque: the same set, same sign. pycapacity rounds its torque vertices to 7 decimals before mapping
# them to forces, so its vertices carry ~1e-9 relative noise (1.3e-9 seen over 50 postures): we
# compare vertex sets and volumes at 1e-8 relative (ten times that floor) and check our own vertices
# against the constraints at 1e-12. Its acceleration polytope {J M^-1 (tau - t_bias)} is not rounded:
# 1e-9 relative. Its force ellipsoid {F : ||diag(t_max)^-1 J^T F|| <= 1} has no c_omp and no bias: with
# A = I and symmetric limits our c_omp is 1 and the ellipse about F_bias = 0 (no bias) is the same set,
# radii = 1 / sigma.

PANDA_ARM = tuple(f"panda_joint{i}" for i in range(1, 8))


@pytest.fixture(scope="module")
def panda_side_by_side():
    """J, M and the gravity torque of the Panda at 5 random postures, from pinocchio, and our chain."""
    pin = pytest.importorskip("pinocchio")
    path = robot_urdf("panda")
    chain = ChainArm.from_urdf(path, link="panda_hand_tcp", axes="xyz")
    model = pin_model(pin, path, PANDA_ARM)
    q, _ = random_state(chain, np.random.default_rng(13), 5)
    refs = [pin_dynamics(pin, model, "panda_hand_tcp", x, np.zeros(7)) for x in q]
    jac = np.array([r[0][:3] for r in refs])
    return {
        "q": q,
        "chain": chain,
        "jac": jac,
        "mass": np.array([r[2] for r in refs]),
        "gravity": np.array([r[4] for r in refs]),
        "effort": np.array(model.effortLimit),
    }


def test_panda_effort_limits_agree_with_pinocchio(panda_side_by_side):
    np.testing.assert_array_equal(panda_side_by_side["chain"].effort, panda_side_by_side["effort"])


@pytest.mark.slow  # MJX compiles the Panda in 30-60 s on 2 cores; the toy arm above is the fast variant
def test_panda_dynamics_agree_pinocchio_chain_and_mujoco_arm(panda_side_by_side):
    ref = panda_side_by_side
    mj = MujocoArm.from_urdf(robot_urdf("panda"), site="panda_hand_tcp", axes="xyz")
    assert mj.joints == PANDA_ARM
    for dyn in (ref["chain"].dynamics(ref["q"]), mj.dynamics(ref["q"])):
        assert rel(dyn.jacobian, ref["jac"]) < 1e-12
        assert rel(dyn.mass_matrix, ref["mass"]) < 1e-12
        assert rel(dyn.bias, ref["gravity"]) < 1e-12
        np.testing.assert_allclose(dyn.gravity, np.broadcast_to([0, 0, -9.81], (5, 3)))


def test_panda_force_ellipsoid_radii_match_pycapacity(panda_side_by_side):
    capacity = importlib.import_module("pycapacity.robot")
    ref = panda_side_by_side
    act = ref["chain"].actuation()
    for b in range(len(ref["q"])):
        ellipsoid = capacity.force_ellipsoid(ref["jac"][b], ref["effort"])
        dyn = jaxime.Dynamics.create(ref["jac"][b])  # no bias: pycapacity's ellipsoid is centred at 0
        ime = jaxime.extended_ime_from_dynamics(dyn, act, 0.0)
        assert float(ime.c_omp) == pytest.approx(1.0, abs=1e-15)
        assert rel(np.sort(1 / np.asarray(ime.sigma)), np.sort(ellipsoid.radii)) < 1e-12


def _vertex_sets_agree(ours, theirs, tol):
    """Every vertex of each set lies within ``tol * max |x|`` of a vertex of the other."""
    scale = np.max(np.abs(theirs))
    dist = np.linalg.norm(ours[:, None, :] - theirs[None, :, :], axis=-1)
    return dist.min(1).max() <= tol * scale and dist.min(0).max() <= tol * scale


def test_panda_force_polytope_matches_pycapacity(panda_side_by_side):
    capacity = importlib.import_module("pycapacity.robot")
    hull = importlib.import_module("scipy.spatial").ConvexHull
    ref = panda_side_by_side
    act = ref["chain"].actuation()
    dyn = jaxime.Dynamics.create(ref["jac"], ref["mass"], ref["gravity"])
    poly = jaxime.force_polytope_from_dynamics(dyn, act, 0.0)
    for b in range(len(ref["q"])):
        peer = capacity.force_polytope(ref["jac"][b], ref["effort"], -ref["effort"], ref["gravity"][b])
        theirs = np.asarray(peer.vertices).T  # (K, 3) rows; pycapacity gives (3, K) columns
        ours = np.asarray(poly.vertices[b])[np.asarray(poly.vertex_mask[b])]
        torque = ours @ ref["jac"][b] + ref["gravity"][b]  # Q F + b, Q = J^T
        assert np.all(np.abs(torque) <= ref["effort"] * (1 + 1e-12))
        assert _vertex_sets_agree(ours, theirs, 1e-8)
        assert hull(ours).volume == pytest.approx(hull(theirs).volume, rel=1e-8)


def test_panda_acceleration_polytope_matches_pycapacity(panda_side_by_side):
    capacity = importlib.import_module("pycapacity.robot")
    hull = importlib.import_module("scipy.spatial").ConvexHull
    ref = panda_side_by_side
    act = ref["chain"].actuation()
    dyn = jaxime.Dynamics.create(ref["jac"], ref["mass"], ref["gravity"])
    poly = jaxime.acceleration_polytope_from_dynamics(dyn, act, 0.0, redundancy="dynamic")
    for b in range(len(ref["q"])):
        peer = capacity.acceleration_polytope(
            ref["jac"][b], ref["mass"][b], ref["effort"], -ref["effort"], ref["gravity"][b]
        )
        theirs = np.asarray(peer.vertices).T
        ours = np.asarray(poly.vertices[b])[np.asarray(poly.vertex_mask[b])]
        assert _vertex_sets_agree(ours, theirs, 1e-9)
        assert hull(ours).volume == pytest.approx(hull(theirs).volume, rel=1e-9)
        # Facets: pycapacity's H x <= d (unit rows in +- pairs) against ours, as sets of (normal, offset).
        scale = np.max(np.abs(theirs))
        facets = np.c_[np.asarray(peer.H), np.asarray(peer.d).ravel() / scale]
        live = np.isfinite(np.asarray(poly.offsets[b]))
        mine = np.c_[np.asarray(poly.normals[b])[live], np.asarray(poly.offsets[b])[live] / scale]
        gap = np.linalg.norm(facets[:, None] - mine[None], axis=-1)
        assert gap.min(1).max() < 1e-9 and gap.min(0).max() < 1e-9
