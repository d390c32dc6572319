"""Best-posture search against brute-force grids, and the postures it searches over."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxime

REL = 1e-3  # the search must be at least as good as the grid's best, to this relative tolerance


def paper_arm():
    return jaxime.PlanarArm.paper_simulation(), jaxime.Actuation.biarticular()


def three_link():
    arm = jaxime.PlanarArm.create([0.5, 0.4, 0.3], [1.0, 0.8, 0.6])
    a = [[1, 0, 0, 1, 0, 1], [0, 1, 0, 1, 1, 1], [0, 0, 1, 0, 1, 1]]
    return arm, jaxime.Actuation.create(a, 0.5)


def index_values(arm, act, q, objective, inv_mass, direction):
    """The objective at postures ``q`` straight from the core's two calls, as numpy."""
    if objective in ("w_v", "w_m", "w_r", "force"):
        ime = jaxime.extended_ime(arm, act, q, inv_mass=inv_mass)
        if objective != "force":
            return np.asarray(getattr(ime, objective))
        d = np.asarray(direction, float) / np.linalg.norm(direction)
        shape, center = np.asarray(ime.shape_matrix), np.asarray(ime.center)
        return center @ d + np.sqrt(np.einsum("...i,...ij,...j->...", d, shape, d))
    if q.shape[-1] > 2:
        # The redundant polygon takes one posture per call: map it over the batch.
        flat = jnp.asarray(q).reshape(-1, q.shape[-1])
        poly = jax.vmap(lambda p: jaxime.force_polytope(arm, act, p, inv_mass=inv_mass))(flat)
        verts = np.asarray(poly.vertices).reshape(q.shape[:-1] + poly.vertices.shape[1:])
        inrad = np.asarray(poly.inradius).reshape(q.shape[:-1])
    else:
        poly = jaxime.force_polytope(arm, act, q, inv_mass=inv_mass)
        verts, inrad = np.asarray(poly.vertices), np.asarray(poly.inradius)
    if objective == "inradius":
        return inrad
    d = np.asarray(direction, float) / np.linalg.norm(direction)
    return np.max(verts @ d, -1)


def self_motion_sweep(arm, target, count):
    """Every posture of a 3-link arm with its end point at ``target`` on a ``q_1`` grid, both elbows (numpy)."""
    l1, l2, l3 = np.asarray(arm.lengths)
    q1 = np.linspace(-np.pi, np.pi, count)
    px, py = l1 * np.cos(q1), l1 * np.sin(q1)
    dx, dy = target[0] - px, target[1] - py
    r = np.hypot(dx, dy)
    ok = (r >= abs(l2 - l3)) & (r <= l2 + l3)
    c3 = np.clip((r**2 - l2**2 - l3**2) / (2 * l2 * l3), -1, 1)
    out = []
    for sign in (1.0, -1.0):
        q3 = sign * np.arccos(c3)
        q2 = np.arctan2(dy, dx) - np.arctan2(l3 * np.sin(q3), l2 + l3 * np.cos(q3)) - q1
        out.append(np.stack([q1, q2, q3], -1)[ok])
    return np.concatenate(out)


def assert_at_least(found, reference):
    assert found >= reference - REL * abs(reference), f"search {found!r} below the grid's best {reference!r}"


TWO_LINK = [
    ("w_v", None),
    ("w_m", None),
    ("w_r", None),
    ("inradius", None),
    ("force", (1.0, 0.0)),
    ("polytope_force", (0.6, -0.8)),
]


@pytest.mark.parametrize("objective,direction", TWO_LINK)
def test_two_link_search_is_at_least_the_grid_best(objective, direction):
    arm, act = paper_arm()
    res = jaxime.optim.optimize_posture(arm, act, objective, inv_mass=2.0, direction=direction)
    if direction is None:
        # Without gravity the indices do not depend on q1: a dense 1-D grid over q2 is the whole search.
        q2 = np.linspace(-np.pi, np.pi, 20001)
        q = np.stack([np.zeros_like(q2), q2], -1)
    else:
        g = np.linspace(-np.pi, np.pi, 361)
        q = np.stack(np.meshgrid(g, g, indexing="ij"), -1).reshape(-1, 2)
    ref = index_values(arm, act, jnp.asarray(q), objective, 2.0, direction)
    assert bool(res.converged) and bool(res.reachable)
    assert_at_least(float(res.objective), float(np.nanmax(ref)))
    # The reported value is the objective at the reported posture.
    again = index_values(arm, act, res.q, objective, 2.0, direction)
    np.testing.assert_allclose(float(res.objective), float(again), rtol=1e-12)
    assert np.all(np.asarray(res.q) >= -np.pi) and np.all(np.asarray(res.q) <= np.pi)


def test_infinite_load_volume_is_unbounded_and_reached_at_a_singular_posture():
    arm, act = paper_arm()
    res = jaxime.optim.optimize_posture(arm, act, "w_v", inv_mass=0.0)
    assert float(res.objective) == np.inf and bool(res.converged)
    q2 = float(res.q[1])
    assert min(abs(q2), abs(abs(q2) - np.pi)) == 0.0
    # w_m stays finite there, and its search converges to the grid's best (a kink: a circle).
    res_m = jaxime.optim.optimize_posture(arm, act, "w_m", inv_mass=0.0)
    q2s = np.linspace(-np.pi, np.pi, 20001)
    ref = index_values(arm, act, jnp.asarray(np.stack([0 * q2s, q2s], -1)), "w_m", 0.0, None)
    assert bool(res_m.converged)
    assert_at_least(float(res_m.objective), float(ref.max()))


def test_joint_limits_hold_and_a_maximum_on_a_limit_is_reached_exactly():
    arm, act = paper_arm()
    # The best w_m is near q2 = +-2.09; limiting q2 to [0.3, 1.2] puts the maximum on the upper limit.
    res = jaxime.optim.optimize_posture(arm, act, "w_m", inv_mass=2.0, joint_lower=(-1.0, 0.3), joint_upper=(1.0, 1.2))
    q = np.asarray(res.q)
    assert -1.0 <= q[0] <= 1.0 and q[1] == 1.2
    q2 = np.linspace(0.3, 1.2, 5001)
    ref = index_values(arm, act, jnp.asarray(np.stack([0 * q2, q2], -1)), "w_m", 2.0, None)
    assert_at_least(float(res.objective), float(ref.max()))


@pytest.mark.parametrize(
    "objective,direction",
    [
        ("w_m", None),
        pytest.param("inradius", None, marks=pytest.mark.slow),
        pytest.param("force", (0.0, 1.0), marks=pytest.mark.slow),
    ],
)
def test_three_link_search_at_targets_is_at_least_the_self_motion_sweep(objective, direction):
    arm, act = three_link()
    targets = np.array([[0.6, 0.4], [0.05, 0.02], [-0.2, 1.15], [2.0, 0.0]])
    res = jaxime.optim.optimize_posture(arm, act, objective, inv_mass=2.0, direction=direction, target=targets)
    assert res.q.shape == (4, 3) and res.objective.shape == (4,)
    end = np.asarray(jaxime.planar.forward_kinematics(arm, res.q))
    for i, t in enumerate(targets[:3]):
        assert bool(res.reachable[i]) and bool(res.converged[i])
        np.testing.assert_allclose(end[i], t, atol=1e-12)
        qs = self_motion_sweep(arm, t, 20001)
        ref = index_values(arm, act, jnp.asarray(qs), objective, 2.0, direction)
        assert_at_least(float(res.objective[i]), float(np.nanmax(ref)))
    # Out of reach: flagged, and solved at the nearest reachable point (the stretched arm).
    assert not bool(res.reachable[3])
    np.testing.assert_allclose(end[3], [1.2, 0.0], atol=1e-12)
    np.testing.assert_allclose(np.asarray(res.target[3]), [1.2, 0.0], atol=1e-12)


def test_batched_searches_keep_the_batch_shape():
    arm, act = paper_arm()
    d = np.array([[[1.0, 0.0], [0.0, 1.0], [-1.0, 0.0]], [[0.0, -1.0], [1.0, 1.0], [1.0, -1.0]]])
    res = jaxime.optim.optimize_posture(arm, act, "force", inv_mass=2.0, direction=d)
    assert res.q.shape == (2, 3, 2) and res.objective.shape == (2, 3) and res.restart_q.shape == (2, 3, 8, 2)
    # Each case is the search on its own (from other random starts, so to the convergence tolerance).
    one = jaxime.optim.optimize_posture(arm, act, "force", inv_mass=2.0, direction=d[1, 2])
    np.testing.assert_allclose(float(res.objective[1, 2]), float(one.objective), rtol=1e-7)


def test_nan_in_the_objective_stops_the_search_with_the_step_and_posture():
    arm, act = paper_arm()
    bad = act.replace(upper=jnp.array([2 / 3, jnp.nan, 2 / 3]))
    with pytest.raises(ValueError, match=r"'w_m' or its gradient became NaN at step 0 of restart 0.*posture q = \("):
        jaxime.optim.optimize_posture(arm, bad, "w_m", inv_mass=2.0)


def test_too_few_steps_are_not_reported_as_converged():
    arm, act = paper_arm()
    res = jaxime.optim.optimize_posture(arm, act, "w_m", inv_mass=2.0, learning_rate=1e-7)
    assert not bool(res.converged)


def test_arguments_are_checked():
    arm, act = paper_arm()
    with pytest.raises(ValueError, match="objective: expected one of"):
        jaxime.optim.optimize_posture(arm, act, "w_x")
    with pytest.raises(ValueError, match="direction: objective 'force' needs"):
        jaxime.optim.optimize_posture(arm, act, "force")
    with pytest.raises(ValueError, match="target: expected shape"):
        jaxime.optim.optimize_posture(arm, act, target=[1.0, 2.0, 3.0])
    with pytest.raises(ValueError, match="joint_lower, joint_upper"):
        jaxime.optim.optimize_posture(arm, act, joint_lower=(0.0, 1.0), joint_upper=(0.5, 0.5))


def test_self_motion_posture_is_exact_and_continuous_through_the_elbow_flip():
    arm, _ = three_link()
    rng = np.random.default_rng(0)
    r = rng.uniform(0.02, 1.19, 50)
    phi = rng.uniform(-np.pi, np.pi, 50)
    targets = np.stack([r * np.cos(phi), r * np.sin(phi)], -1)
    angle = np.linspace(-np.pi, np.pi, 2001)
    posture = jax.jit(jaxime.planar.self_motion_posture, static_argnums=3)
    for loop in (0, 1):
        q, gap = posture(arm, jnp.asarray(angle)[:, None], jnp.asarray(targets), loop)
        end = np.asarray(jaxime.planar.forward_kinematics(arm, q))
        np.testing.assert_allclose(end, np.broadcast_to(targets, end.shape), atol=1e-12)
        assert float(jnp.max(gap)) < 1e-12
        # Neighbouring angles give neighbouring postures (no jump where the elbow branch flips).
        step = np.abs(np.angle(np.exp(1j * np.diff(np.asarray(q), axis=0))))
        assert step.max() < 0.2


def test_posture_at_target_meets_reachable_targets_and_reports_the_gap():
    arm, _ = paper_arm()
    q, gap = jaxime.planar.posture_at_target(
        arm, jnp.zeros((3, 0)), jnp.array([[1.2, 0.5], [0.0, 0.3], [2.5, 0.0]]), jnp.array([1.0, -1.0, 1.0])
    )
    end = np.asarray(jaxime.planar.forward_kinematics(arm, q))
    np.testing.assert_allclose(end[:2], [[1.2, 0.5], [0.0, 0.3]], atol=1e-12)
    np.testing.assert_allclose(np.asarray(gap), [0.0, 0.0, 0.5], atol=1e-12)
    assert float(q[0, 1]) > 0 > float(q[1, 1])


def test_grid_search_matches_the_dense_grid():
    arm, act = paper_arm()
    res = jaxime.optim.grid_search_posture(arm, act, "w_r", inv_mass=2.0, resolution=81)
    g = np.linspace(-np.pi, np.pi, 81)
    q = np.stack(np.meshgrid(g, g, indexing="ij"), -1).reshape(-1, 2)
    ref = index_values(arm, act, jnp.asarray(q), "w_r", 2.0, None)
    np.testing.assert_allclose(float(res.objective), ref.max(), rtol=1e-12)


def test_float32_search_keeps_its_dtype():
    arm = jaxime.PlanarArm.paper_simulation(dtype=jnp.float32)
    act = jaxime.Actuation.biarticular(dtype=jnp.float32)
    res = jaxime.optim.optimize_posture(arm, act, "w_m", inv_mass=2.0)
    for name in ("q", "objective", "end_point", "restart_q", "restart_objective"):
        assert getattr(res, name).dtype == jnp.float32, name
    # The float64 search's optimum, to float32 accuracy; and that optimum is at least a dense grid's best.
    best = jaxime.optim.optimize_posture(*paper_arm(), "w_m", inv_mass=2.0).objective
    assert abs(float(res.objective) - float(best)) < 1e-5 * float(best)
    g = np.linspace(-np.pi, np.pi, 81)
    q = np.stack(np.meshgrid(g, g, indexing="ij"), -1).reshape(-1, 2)
    assert float(best) >= index_values(*paper_arm(), jnp.asarray(q), "w_m", 2.0, None).max() - 1e-9


def test_two_link_at_a_target_takes_the_better_elbow_branch():
    arm, act = paper_arm()
    t = np.array([1.0, 0.5])
    res = jaxime.optim.optimize_posture(arm, act, "inradius", inv_mass=2.0, target=t)
    both = [jaxime.planar.posture_at_target(arm, jnp.zeros((0,)), jnp.asarray(t), e)[0] for e in (1.0, -1.0)]
    ref = [float(index_values(arm, act, q, "inradius", 2.0, None)) for q in both]
    np.testing.assert_allclose(float(res.objective), max(ref), rtol=1e-12)
    np.testing.assert_allclose(np.asarray(res.end_point), t, atol=1e-12)
