"""Bad input raises ValueError or TypeError whose message names the offending argument."""

import re

import jax.numpy as jnp
import numpy as np
import pytest

import jaxime

A2 = [[1.0, 0.0, 1.0], [0.0, 1.0, 1.0]]


def _raises(exc, name, fn, *args, **kwargs):
    with pytest.raises(exc) as info:
        fn(*args, **kwargs)
    named = re.search(rf"(^|\W){re.escape(name)}(\W|$)", str(info.value))
    assert named, f"message does not name {name!r}: {info.value}"
    return info.value


# ---------------------------------------------------------------- PlanarArm


@pytest.mark.parametrize(
    "kwargs,name",
    [
        (dict(lengths=[[1.0, 1.0]]), "lengths"),
        (dict(lengths=[]), "lengths"),
        (dict(lengths=[1.0, 1.0], masses=[1.0]), "masses"),
        (dict(lengths=[1.0, 1.0], com=[0.5, 0.5, 0.5]), "com"),
        (dict(lengths=[1.0, 1.0], inertia=[[0.1, 0.1]]), "inertia"),
        (dict(lengths=[1.0, 1.0], gravity=[0.0, -9.8, 0.0]), "gravity"),
    ],
)
def test_arm_with_wrong_shapes_raises_naming_the_argument(kwargs, name):
    _raises(ValueError, name, jaxime.PlanarArm.create, **kwargs)


@pytest.mark.parametrize(
    "kwargs,name",
    [
        (dict(lengths=[1.0, -1.0]), "lengths"),
        (dict(lengths=[1.0, 0.0]), "lengths"),
        (dict(lengths=[1.0, 1.0], masses=[1.0, -0.5]), "masses"),
        (dict(lengths=[1.0, 1.0], masses=[0.0, 1.0]), "masses"),
        (dict(lengths=[1.0, 1.0], inertia=[0.1, -0.1]), "inertia"),
    ],
)
def test_arm_with_nonpositive_parameters_raises_naming_the_argument(kwargs, name):
    _raises(ValueError, name, jaxime.PlanarArm.create, **kwargs)


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
@pytest.mark.parametrize("name", ["lengths", "masses", "com", "inertia", "gravity"])
def test_arm_with_non_finite_parameters_raises_naming_the_argument(name, bad):
    kwargs = dict(lengths=[1.0, 0.8], masses=[1.0, 0.5], com=[0.5, 0.4], inertia=[0.1, 0.05], gravity=[0.0, -9.8])
    kwargs[name] = list(kwargs[name])
    kwargs[name][1] = bad
    _raises(ValueError, name, jaxime.PlanarArm.create, **kwargs)


def test_arm_with_non_numeric_input_raises_type_error():
    _raises(TypeError, "lengths", jaxime.PlanarArm.create, ["a", "b"])
    _raises(TypeError, "masses", jaxime.PlanarArm.create, [1.0, 1.0], masses=[[1.0], [1.0, 2.0]])


# ---------------------------------------------------------------- Actuation


@pytest.mark.parametrize(
    "args,kwargs,name",
    [
        (([1.0, 0.0],), dict(limits=1.0), "alignment"),
        ((A2,), dict(limits=[1.0, 1.0]), "limits"),
        ((A2,), dict(lower=[-1.0, -1.0], upper=[1.0, 1.0, 1.0]), "lower"),
        ((A2,), dict(lower=[-1.0, -1.0, -1.0], upper=[[1.0, 1.0, 1.0]]), "upper"),
        ((A2,), dict(limits=[1.0, 1.0, 1.0], names=("a", "b")), "names"),
    ],
)
def test_actuation_with_wrong_shapes_raises_naming_the_argument(args, kwargs, name):
    _raises(ValueError, name, jaxime.Actuation.create, *args, **kwargs)


def test_actuation_with_lower_above_upper_raises():
    err = _raises(ValueError, "lower", jaxime.Actuation.create, A2, lower=[-1.0, 0.5, -1.0], upper=[1.0, 0.2, 1.0])
    assert "upper" in str(err)


def test_actuation_with_negative_symmetric_limits_raises():
    _raises(ValueError, "limits", jaxime.Actuation.create, A2, [1.0, -1.0, 1.0])


def test_actuation_needs_limits_or_both_bounds():
    _raises(ValueError, "limits", jaxime.Actuation.create, A2)
    _raises(ValueError, "limits", jaxime.Actuation.create, A2, lower=[-1.0, -1.0, -1.0])
    both = dict(lower=[-1.0, -1.0, -1.0], upper=[1.0, 1.0, 1.0])
    _raises(ValueError, "limits", jaxime.Actuation.create, A2, [1.0, 1.0, 1.0], **both)


@pytest.mark.parametrize("bad", [np.nan, np.inf])
@pytest.mark.parametrize("name", ["alignment", "limits", "lower", "upper"])
def test_actuation_with_non_finite_parameters_raises_naming_the_argument(name, bad):
    a = np.array(A2)
    lo, hi = -np.ones(3), np.ones(3)
    if name == "alignment":
        a[0, 1] = bad
        args, kwargs = (a,), dict(limits=1.0)
    elif name == "limits":
        args, kwargs = (a,), dict(limits=[1.0, bad, 1.0])
    else:
        (lo if name == "lower" else hi)[1] = bad if name == "upper" else -bad
        args, kwargs = (a,), dict(lower=lo, upper=hi)
    # limits = inf becomes lower = -inf, upper = inf: either name is a fair answer.
    with pytest.raises(ValueError) as info:
        jaxime.Actuation.create(*args, **kwargs)
    names = {"limits": ("limits", "lower", "upper")}.get(name, (name,))
    assert any(re.search(rf"(^|\W){n}(\W|$)", str(info.value)) for n in names), str(info.value)


@pytest.mark.parametrize(
    "alignment,kwargs",
    [
        ([[1.0, 2.0, 3.0], [2.0, 4.0, 6.0]], dict(limits=1.0)),  # dependent rows
        ([[1.0, 0.0], [0.0, 0.0]], dict(limits=1.0)),  # joint 2 undriven
        ([[1.0, 0.0, 1.0], [0.0, 1.0, 1.0]], dict(lower=[0.0, -1.0, 0.0], upper=[0.0, 1.0, 0.0])),  # zero-width bounds
    ],
)
def test_rank_deficient_alignment_raises_naming_the_alignment(alignment, kwargs):
    _raises(ValueError, "alignment", jaxime.Actuation.create, alignment, **kwargs)


def test_actuation_with_non_numeric_alignment_raises_type_error():
    _raises(TypeError, "alignment", jaxime.Actuation.create, [["a", "b"], ["c", "d"]], 1.0)


# ------------------------------------------------------------------ the IME


@pytest.fixture(scope="module")
def arm_act():
    return jaxime.PlanarArm.paper_simulation(), jaxime.Actuation.biarticular()


@pytest.mark.parametrize(
    "kwargs,name",
    [
        (dict(q=[0.1, 0.2, 0.3]), "q"),
        (dict(q=0.1), "q"),
        (dict(q=[0.1, 0.2], qd=[0.1, 0.2, 0.3]), "qd"),
        (dict(q=[[0.1, 0.2]] * 3, qd=[[0.1, 0.2]] * 2), "qd"),
    ],
)
def test_ime_with_wrong_posture_shapes_raises_naming_the_argument(arm_act, kwargs, name):
    arm, act = arm_act
    _raises(ValueError, name, jaxime.extended_ime, arm, act, **kwargs)


@pytest.mark.parametrize("name", ["q", "qd"])
def test_ime_with_non_finite_postures_raises(arm_act, name):
    arm, act = arm_act
    kwargs = dict(q=[0.1, 0.2], qd=[0.0, 0.0])
    kwargs[name] = [0.1, np.nan]
    _raises(ValueError, name, jaxime.extended_ime, arm, act, **kwargs)


@pytest.mark.parametrize("value", [-1.0, np.nan, np.inf, [0.5, -0.1]])
def test_ime_with_bad_inv_mass_raises(arm_act, value):
    arm, act = arm_act
    _raises(ValueError, "inv_mass", jaxime.extended_ime, arm, act, [0.1, 0.2], None, value)


@pytest.mark.parametrize("value", [-1.0, np.nan, np.inf])
def test_acceleration_ime_with_bad_mass_raises(arm_act, value):
    arm, act = arm_act
    _raises(ValueError, "mass", jaxime.extended_ime_acceleration, arm, act, [0.1, 0.2], None, value)


def test_unknown_weighting_raises_naming_the_argument(arm_act):
    arm, act = arm_act
    for fn in (jaxime.extended_ime, jaxime.extended_ime_acceleration):
        _raises(ValueError, "weighting", fn, arm, act, [0.1, 0.2], weighting="max-norm")
    _raises(ValueError, "weighting", jaxime.core.torque_shape, act, "L2")
    _raises(ValueError, "weighting", jaxime.compensation_factor, act, "L2")
    _raises(ValueError, "weighting", jaxime.torque_ellipse, act, "L2")


def test_actuation_for_another_number_of_joints_raises(arm_act):
    arm, _ = arm_act
    act3 = jaxime.Actuation.conventional((1.0, 1.0, 1.0))
    _raises(ValueError, "actuation", jaxime.extended_ime, arm, act3, [0.1, 0.2])


def test_wrong_object_types_raise_type_error(arm_act):
    arm, act = arm_act
    _raises(TypeError, "arm", jaxime.extended_ime, "arm", act, [0.1, 0.2])
    _raises(TypeError, "actuation", jaxime.extended_ime, arm, np.eye(2), [0.1, 0.2])
    _raises(TypeError, "dynamics", jaxime.extended_ime_from_dynamics, arm, act)


def test_dynamics_with_wrong_shapes_raise_naming_the_field(arm_act):
    arm, act = arm_act
    dyn = jaxime.dynamics(arm, jnp.array([0.1, 0.2]))
    wrong = (("mass_matrix", jnp.eye(3)), ("jdot_qd", jnp.zeros(3)), ("bias", jnp.zeros(3)), ("gravity", jnp.zeros(3)))
    for field, bad in wrong:
        _raises(ValueError, field, jaxime.extended_ime_from_dynamics, dyn.replace(**{field: bad}), act)
    _raises(ValueError, "jacobian", jaxime.extended_ime_from_dynamics, dyn.replace(jacobian=jnp.zeros(2)), act)


def test_more_task_axes_than_joints_raises():
    dyn = jaxime.Dynamics(jnp.zeros((2, 1)), jnp.zeros(2), jnp.eye(1), jnp.zeros(1), jnp.zeros(2))
    act = jaxime.Actuation.conventional((1.0,))
    _raises(ValueError, "jacobian", jaxime.extended_ime_from_dynamics, dyn, act)


def test_zonotope_vertices_need_two_joints():
    _raises(ValueError, "alignment", jaxime.core.zonotope_vertices, jaxime.Actuation.conventional((1.0, 1.0, 1.0)))


# ------------------------------------------------------------ readings and the polytope


@pytest.mark.parametrize("fn", ["extended_ime", "extended_ime_acceleration", "force_polytope", "acceleration_polytope"])
def test_unknown_redundancy_raises_naming_the_argument(arm_act, fn):
    arm, act = arm_act
    _raises(ValueError, "redundancy", getattr(jaxime, fn), arm, act, [0.1, 0.2], redundancy="pseudo-inverse")


def test_force_polytope_of_a_six_axis_task_raises_naming_the_jacobian():
    """The exact polytope is planar (m = 2) or spatial (m = 3); force and moment (m = 6) are refused before any work."""
    dyn = jaxime.Dynamics(jnp.ones((6, 6)) + jnp.eye(6), jnp.zeros(6), jnp.eye(6), jnp.zeros(6), jnp.zeros(6))
    act = jaxime.Actuation.conventional(np.ones(6))
    for fn in (jaxime.force_polytope_from_dynamics, jaxime.acceleration_polytope_from_dynamics):
        with pytest.raises(ValueError) as info:
            fn(dyn, act)
        assert "dynamics.jacobian" in str(info.value) and "m = 6" in str(info.value), str(info.value)


# ------------------------------------------------------------------ the front door

FRONT_DOOR = (
    "Actuation",
    "Dynamics",
    "ExtendedIME",
    "Planar2Indices",
    "PlanarArm",
    "Polytope",
    "SweepResult",
    "TorqueEllipse",
    "acceleration_polytope",
    "acceleration_polytope_from_dynamics",
    "compensation_factor",
    "dynamics",
    "ellipse_support",
    "extended_ime",
    "extended_ime_acceleration",
    "extended_ime_acceleration_from_dynamics",
    "extended_ime_from_dynamics",
    "force_polytope",
    "force_polytope_from_dynamics",
    "planar2_indices",
    "polytope_support",
    "sweep",
    "torque_ellipse",
)


def test_front_door_holds_the_core_names_and_each_resolves():
    assert set(FRONT_DOOR) <= set(jaxime.__all__)
    for name in jaxime.__all__:
        assert not name.startswith("_") and getattr(jaxime, name) is not None, name


@pytest.mark.parametrize(
    "name,home",
    [
        ("forward_kinematics", "planar"),
        ("jacobian", "planar"),
        ("mass_matrix", "planar"),
        ("generators", "core"),
        ("torque_center", "core"),
        ("zonotope_vertices", "core"),
    ],
)
def test_moved_names_live_in_their_subpackage_not_at_the_top(name, home):
    assert callable(getattr(getattr(jaxime, home), name))
    assert name not in jaxime.__all__
    with pytest.raises(AttributeError, match=name):
        getattr(jaxime, name)


@pytest.mark.parametrize("name", ["planar2_polytope", "ForcePolytope"])
def test_removed_names_are_gone(name):
    """``planar2_polytope`` duplicated ``force_polytope``; ``ForcePolytope`` is ``Polytope``."""
    with pytest.raises(AttributeError, match=name):
        getattr(jaxime, name)
    assert not hasattr(jaxime.planar, name) and not hasattr(jaxime.core, name)
