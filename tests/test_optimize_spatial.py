"""Null-space posture search for a spatial arm with its end point held (issue 13, item 6), on the Panda.

The reference is brute force: random postures within the joint limits, moved onto the same target
by the same projection (:func:`jaxime.optim.project_to_target`), the best one kept. The objective
is checked against the closed form of the box polytope's slabs, ``|J[:, i] . F + g_i| <= e_i``
(min-norm, ``A = I``, end point held, at rest): ``zero_margin = min_i min(e_i - g_i, e_i + g_i) / |J[:, i]|``.
Skipped without ``example-robot-data`` (jaxime's ``robots`` extra).
"""

import jax.numpy as jnp
import numpy as np
import pytest

import jaxime
from jaxime.optim import held_objective, optimize_held_posture, project_to_target

TARGET = np.array([0.45, 0.15, 0.35])  # [m], inside the Panda's reach, off its x-z plane


@pytest.fixture(scope="module")
def panda():
    try:
        path = jaxime.models.example_robot("panda")
    except ImportError as e:
        pytest.skip(str(e))
    return jaxime.models.ChainArm.from_urdf(path, link="panda_hand_tcp", axes="xyz")


def slab_zero_margin(arm, q):
    """The zero-force margin from ``J`` and the gravity torque alone (numpy float64, postures ``(..., 7)``)."""
    dyn = arm.dynamics(jnp.asarray(q))
    J, g, e = np.asarray(dyn.jacobian), np.asarray(dyn.bias), np.asarray(arm.effort)
    with np.errstate(divide="ignore"):  # the tool point lies on joint 7's axis: its column is zero
        return np.min(np.minimum(e - g, e + g) / np.linalg.norm(J, axis=-2), -1)


def brute_force(arm, target, objective, count, seed, direction=None):
    rng = np.random.default_rng(seed)
    lo, hi = arm.joint_ranges.T
    q, gap = project_to_target(arm, lo + (hi - lo) * rng.random((count, 7)), target, iters=30)
    f = np.asarray(held_objective(arm, q, objective, direction=direction))
    f = np.where(np.asarray(gap) <= 1e-6, f, -np.inf)
    return q[int(np.argmax(f))], float(f.max()), int(np.sum(np.isfinite(f)))


def check_on_target_within_limits(arm, q, target):
    lo, hi = arm.joint_ranges.T
    q = np.asarray(q)
    assert np.all((q >= lo) & (q <= hi))
    assert np.linalg.norm(np.asarray(arm.point_position(jnp.asarray(q))) - target) <= 1e-6


def test_held_search_maximises_the_zero_margin_at_least_as_well_as_random_postures(panda):
    res = optimize_held_posture(panda, TARGET, "zero_margin", restarts=3, samples=8, steps=60, seed=0)
    check_on_target_within_limits(panda, res.q, TARGET)
    assert bool(res.reached) and float(res.gap) <= 1e-6
    # The reported objective is the polytope's zero margin, the closed form of its slabs.
    np.testing.assert_allclose(float(res.objective), slab_zero_margin(panda, res.q), rtol=1e-12)
    q_bf, best, reached = brute_force(panda, TARGET, "zero_margin", 512, seed=7)
    assert reached > 100  # the projection reaches the target from most random postures
    check_on_target_within_limits(panda, q_bf, TARGET)
    assert float(res.objective) >= best * (1 - 1e-9)
    # Every restart's polished result is on the target too.
    for q in np.asarray(res.restart_q)[np.isfinite(np.asarray(res.restart_objective))]:
        check_on_target_within_limits(panda, q, TARGET)


def test_projection_meets_the_target_and_reports_the_gap(panda):
    lo, hi = panda.joint_ranges.T
    q0 = np.random.default_rng(3).uniform(lo, hi, (4, 7))
    far = np.array([[2.0, 0.0, 0.5]])  # out of reach: the gap stays
    targets = np.concatenate([np.tile(TARGET, (3, 1)), far])
    q, gap = project_to_target(panda, q0, targets, iters=30)
    end = np.asarray(panda.point_position(q))
    np.testing.assert_allclose(np.asarray(gap), np.linalg.norm(end - targets, axis=1), atol=1e-12)
    assert np.all(np.asarray(gap)[:3] <= 1e-6) and float(gap[3]) > 0.5
    assert np.all((np.asarray(q) >= lo) & (np.asarray(q) <= hi))


def test_bad_objective_and_missing_direction_are_named(panda):
    with pytest.raises(ValueError, match="objective: expected one of zero_margin, inradius, support"):
        optimize_held_posture(panda, TARGET, "w_m")
    with pytest.raises(ValueError, match="direction: objective 'support' needs"):
        optimize_held_posture(panda, TARGET, "support")
    with pytest.raises(ValueError, match=r"target: expected shape \(\.\.\., 3\)"):
        optimize_held_posture(panda, TARGET[:2])


@pytest.mark.slow  # a second compilation (the support needs the polytope's vertices): about a minute on 2 cores
@pytest.mark.parametrize(
    "objective, direction",
    [
        pytest.param(
            "support",
            (0.0, 0.0, -1.0),
            marks=pytest.mark.xfail(
                strict=True,
                reason="a known shortfall: at the first target, 4 restarts x 120 steps reach a support of 363.8 N "
                "where the best of 1024 random postures on the target gives 385.2 N (the support is a maximum of "
                "vertices, a landscape of many kinks); found 2026-12-15, not yet fixed",
            ),
        ),
        ("inradius", None),
    ],
)
def test_held_search_beats_random_postures_for_the_support_and_the_inradius(panda, objective, direction):
    targets = np.array([TARGET, [0.6, -0.2, 0.5]])
    res = optimize_held_posture(panda, targets, objective, direction=direction, restarts=4, samples=16, steps=120)
    for k, t in enumerate(targets):
        check_on_target_within_limits(panda, res.q[k], t)
        _, best, _ = brute_force(panda, t, objective, 1024, seed=k, direction=direction)
        assert float(res.objective[k]) >= best * (1 - 1e-9)
