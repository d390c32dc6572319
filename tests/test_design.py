"""Actuator design by gradient against a scan of the budget split, and the workspace objective."""

import jax.numpy as jnp
import numpy as np
import pytest

import jaxime

BI = np.array([[1.0, 0.0, 1.0], [0.0, 1.0, 1.0]])
REGION = (-0.5, 0.5, 0.7, 1.7)  # a 1 m square in front of the paper's simulation arm [m]


def task_postures(arm, points):
    """Elbow-up postures at the task points, by the law of cosines (numpy)."""
    l1, l2 = np.asarray(arm.lengths)
    x, y = points[:, 0], points[:, 1]
    c2 = (x**2 + y**2 - l1**2 - l2**2) / (2 * l1 * l2)
    q2 = np.arccos(c2)
    q1 = np.arctan2(y, x) - np.arctan2(l2 * np.sin(q2), l1 + l2 * np.cos(q2))
    return np.stack([q1, q2], -1)


def split_values(arm, postures, splits, inv_mass):
    """Mean and worst w_m over the postures for each split, one core call per split."""
    out = []
    for x in splits:
        act = jaxime.Actuation.create(BI, x)
        w = np.asarray(jaxime.extended_ime(arm, act, jnp.asarray(postures), inv_mass=inv_mass).w_m)
        out.append((w.mean(), w.min()))
    return np.array(out)


def lattice(budget, r):
    """Splits on the simplex with step budget / r, each actuator at least one step (every joint driven)."""
    pts = [(i, j, r - i - j) for i in range(1, r) for j in range(1, r - i)]
    return budget * np.array(pts, float) / r


@pytest.mark.parametrize("kind", ["mean", "worst"])
def test_design_is_at_least_the_best_split_of_a_lattice(kind):
    arm = jaxime.PlanarArm.paper_simulation()
    points = jaxime.optim.region_points(REGION, 5)
    res = jaxime.optim.design_actuation(arm, BI, 2.0, points=points, kind=kind, inv_mass=2.0, steps=300)
    x = np.asarray(res.limits)
    assert np.all(x >= 0) and abs(x.sum() - 2.0) < 1e-12
    splits = lattice(2.0, 30)
    vals = split_values(arm, task_postures(arm, points), splits, 2.0)
    ref = vals[:, 0 if kind == "mean" else 1]
    best = ref.max()
    assert float(res.objective) >= best * (1 - 1e-3), (float(res.objective), best, splits[ref.argmax()])
    # The reported value is the exact objective at the reported split, and beats the paper's equal split.
    again = split_values(arm, task_postures(arm, points), [x], 2.0)[0]
    np.testing.assert_allclose([float(res.mean), float(res.worst)], again, rtol=1e-10)
    equal = split_values(arm, task_postures(arm, points), [np.full(3, 2 / 3)], 2.0)[0]
    assert float(res.objective) > equal[0 if kind == "mean" else 1]


def test_scan_budget_split_matches_the_core_and_covers_the_simplex():
    arm = jaxime.PlanarArm.paper_simulation()
    points = jaxime.optim.region_points(REGION, 3)
    splits, mean, worst = jaxime.optim.scan_budget_split(arm, BI, 2.0, points=points, inv_mass=2.0, resolution=6)
    assert splits.shape == (28, 3) and np.allclose(splits.sum(1), 2.0)
    inner = np.all(splits > 0, 1) | (np.sum(splits > 0, 1) == 2)
    vals = split_values(arm, task_postures(arm, points), splits[inner], 2.0)
    np.testing.assert_allclose(mean[inner], vals[:, 0], rtol=1e-10)
    np.testing.assert_allclose(worst[inner], vals[:, 1], rtol=1e-10)
    # A lone actuator leaves a joint direction undriven: nothing is guaranteed.
    corners = np.sum(splits > 0, 1) == 1
    assert np.all(mean[corners] == 0) and np.all(worst[corners] == 0)


def test_the_conventional_arm_is_the_edge_without_the_biarticular_actuator():
    arm = jaxime.PlanarArm.paper_simulation()
    points = jaxime.optim.region_points(REGION, 4)
    q = jnp.asarray(task_postures(arm, points))
    conv = jaxime.optim.workspace_objective(arm, jaxime.Actuation.conventional((1.0, 1.0)), q, "mean", inv_mass=2.0)
    edge = jaxime.optim.workspace_objective(arm, jaxime.Actuation.create(BI, (1.0, 1.0, 0.0)), q, "mean", inv_mass=2.0)
    np.testing.assert_allclose(float(edge), float(conv), rtol=1e-12)


def test_soft_minimum_lies_between_min_and_mean_and_tends_to_the_min():
    arm = jaxime.PlanarArm.paper_simulation()
    act = jaxime.Actuation.biarticular()
    q = jnp.asarray(task_postures(arm, jaxime.optim.region_points(REGION, 4)))
    w = np.asarray(jaxime.extended_ime(arm, act, q, inv_mass=2.0).w_m)
    soft = [
        float(jaxime.optim.workspace_objective(arm, act, q, "worst", inv_mass=2.0, temperature=t))
        for t in (1e-1, 1e-2, 1e-4)
    ]
    assert w.min() <= soft[0] <= w.mean() and soft[0] >= soft[1] >= soft[2]
    np.testing.assert_allclose(soft[2], w.min(), atol=1e-4 * np.log(w.size))


def test_unreachable_task_points_are_rejected():
    arm = jaxime.PlanarArm.paper_simulation()
    with pytest.raises(ValueError, match="out of the arm's reach"):
        jaxime.optim.design_actuation(arm, BI, 2.0, points=[[2.5, 0.0], [1.0, 0.5]])
    with pytest.raises(ValueError, match="give exactly one"):
        jaxime.optim.design_actuation(arm, BI, 2.0)
    with pytest.raises(ValueError, match="budget"):
        jaxime.optim.design_actuation(arm, BI, -1.0, points=[[1.0, 0.5]])


@pytest.mark.slow
def test_designing_the_lengths_too_is_at_least_as_good():
    arm = jaxime.PlanarArm.paper_simulation()
    points = jaxime.optim.region_points(REGION, 4)
    split = jaxime.optim.design_actuation(arm, BI, 2.0, points=points, kind="worst", inv_mass=2.0, steps=300)
    both = jaxime.optim.design_actuation(
        arm, BI, 2.0, points=points, kind="worst", inv_mass=2.0, steps=300, optimize_lengths=True
    )
    assert abs(float(jnp.sum(both.lengths)) - 2.0) < 1e-12
    assert float(both.objective) >= float(split.objective) * (1 - 1e-3)
