"""A small MLP that maps a target point to the posture of best w_m, trained through jaxime's index.

The arm has three links (0.5, 0.4, 0.3 m) and six animal-like actuators; the load is 0.5 kg.
The network outputs an angle along each of the (up to) two loops of the target's
self-motion manifold, and :func:`jaxime.planar.self_motion_posture` turns it into a posture whose
end point is on the target by construction. The loss is ``-log w_m`` of both, averaged over
the targets, differentiated through the extended IME; the prediction is the better of the two.
On held-out targets it is compared with the per-target search (:func:`jaxime.optim.optimize_posture`):
the mean ratio of achieved ``w_m`` and the time per target.

    python experiments/learned_posture.py            # about 1-2 minutes on a 2-core CPU
    python experiments/learned_posture.py --quick    # seconds, plus compilation
    python experiments/learned_posture.py --out results   # also writes learned_posture.png
"""

import argparse
import itertools
import os
import time

import jax
import numpy as np

jax.config.update("jax_enable_x64", True)

import jax.numpy as jnp
import optax

import jaxime

INV_MASS = 2.0  # 0.5 kg load


def sample_targets(key, n, reach):
    """Targets uniform over the area of the disc of radius ``0.97 reach`` (minus a small core)."""
    k1, k2 = jax.random.split(key)
    r = reach * jnp.sqrt(jax.random.uniform(k1, (n,), minval=0.03**2, maxval=0.97**2))
    phi = jax.random.uniform(k2, (n,), minval=-jnp.pi, maxval=jnp.pi)
    return jnp.stack([r * jnp.cos(phi), r * jnp.sin(phi)], -1)


def init_mlp(key, sizes):
    params = []
    for k, (m, n) in zip(jax.random.split(key, len(sizes) - 1), itertools.pairwise(sizes), strict=False):
        params.append((jax.random.normal(k, (m, n)) * np.sqrt(1.0 / m), jnp.zeros(n)))
    return params


def mlp(params, x):
    for w, b in params[:-1]:
        x = jnp.tanh(x @ w + b)
    w, b = params[-1]
    return x @ w + b


def postures(params, arm, targets, reach):
    """Both loops' postures for each target, ``(2, T, 3)``: exact end points by construction."""
    out = mlp(params, targets / reach).reshape(-1, 2, 2)  # (T, loop, (cos, sin))
    angle = jnp.arctan2(out[..., 1], out[..., 0])
    q = [jaxime.planar.self_motion_posture(arm, angle[:, k], targets, k)[0] for k in (0, 1)]
    return jnp.stack(q)


def achieved(params, arm, act, targets, reach):
    """The better loop's ``w_m`` and posture for each target."""
    q = postures(params, arm, targets, reach)
    w = jaxime.extended_ime(arm, act, q, inv_mass=INV_MASS).w_m  # (2, T)
    best = jnp.argmax(w, 0)
    return jnp.max(w, 0), jnp.take_along_axis(q, best[None, :, None], 0)[0]


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="small sizes (seconds)")
    parser.add_argument("--out", help="folder for learned_posture.png")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    n_train, n_test, steps, width, batch = (512, 64, 400, 32, 128) if args.quick else (4096, 256, 3000, 64, 256)
    restarts, search_steps = (4, 150) if args.quick else (8, 300)

    arm = jaxime.planar.three_link_arm()
    act = jaxime.planar.animal_actuation(0.5)
    reach = float(jnp.sum(arm.lengths))
    key = jax.random.PRNGKey(args.seed)
    k_train, k_test, k_init, k_batch = jax.random.split(key, 4)
    train = sample_targets(k_train, n_train, reach)
    test = sample_targets(k_test, n_test, reach)
    params = init_mlp(k_init, (2, width, width, 4))
    opt = optax.adam(optax.cosine_decay_schedule(3e-3, steps, alpha=0.03))

    def loss(params, targets):
        q = postures(params, arm, targets, reach)
        w = jaxime.extended_ime(arm, act, q, inv_mass=INV_MASS).w_m
        return -jnp.mean(jnp.log(jnp.maximum(w, 1e-12)))

    @jax.jit
    def train_steps(params, state, key):
        def body(carry, k):
            params, state = carry
            idx = jax.random.randint(k, (batch,), 0, n_train)
            value, grads = jax.value_and_grad(loss)(params, train[idx])
            updates, state = opt.update(grads, state, params)
            return (optax.apply_updates(params, updates), state), value

        (params, state), values = jax.lax.scan(body, (params, state), jax.random.split(key, steps))
        return params, state, values

    t0 = time.perf_counter()
    params, _, curve = jax.block_until_ready(train_steps(params, opt.init(params), k_batch))
    t_train = time.perf_counter() - t0
    print(f"trained {steps} steps (batch {batch}, {n_train} targets, MLP 2-{width}-{width}-4) in {t_train:.1f} s with compilation; "
          f"loss -mean log w_m: {float(curve[0]):.3f} -> {float(curve[-1]):.3f}")  # fmt: skip

    predict = jax.jit(lambda p, t: achieved(p, arm, act, t, reach))
    jax.block_until_ready(predict(params, test))
    t0 = time.perf_counter()
    w_net, q_net = jax.block_until_ready(predict(params, test))
    t_net = time.perf_counter() - t0

    search = lambda: jaxime.optim.optimize_posture(
        arm, act, "w_m", inv_mass=INV_MASS, target=test, restarts=restarts, steps=search_steps
    )
    t0 = time.perf_counter()
    res = jax.block_until_ready(search())
    t_first = time.perf_counter() - t0
    t0 = time.perf_counter()
    res = jax.block_until_ready(search())
    t_search = time.perf_counter() - t0
    w_opt = np.asarray(res.objective)
    ratio = np.asarray(w_net) / w_opt
    end = np.asarray(jaxime.planar.forward_kinematics(arm, q_net))
    print(
        f"held-out targets: {n_test}; end-point error of the network's postures: {np.max(np.abs(end - np.asarray(test))):.1e} m"
    )
    print(f"achieved w_m, network / per-target search: mean {ratio.mean():.4f}, median {np.median(ratio):.4f}, min {ratio.min():.4f}; "
          f"within 1%: {np.mean(ratio > 0.99):.0%}, within 5%: {np.mean(ratio > 0.95):.0%}")  # fmt: skip
    print(f"time per target: network {t_net / n_test * 1e6:.1f} us, search {t_search / n_test * 1e3:.2f} ms "
          f"({restarts} restarts x {search_steps} steps, batched; first call with compilation {t_first:.1f} s) "
          f"-> the network is {t_search / t_net:.0f}x faster")  # fmt: skip
    if args.out:
        write_figure(os.path.join(args.out, "learned_posture.png"), test, w_net, w_opt, np.asarray(curve))


def write_figure(path, targets, w_net, w_opt, curve):
    from jaxime import figures

    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    r = np.hypot(*np.asarray(targets).T)
    with figures.style():
        fig = figures.new_figure(11, 4.2)
        a, b = fig.subplots(1, 2)
        a.plot(curve, color="0.3", lw=0.8)
        a.set_xlabel("training step")
        a.set_ylabel("loss: −mean ln(w_m / 1 N) [–]")
        a.set_title("Training through the extended IME")
        b.plot(r, w_opt, "o", ms=4, mfc="none", color=figures.CONVENTIONAL, label="per-target search")
        b.plot(r, np.asarray(w_net), ".", ms=4, color=figures.BIARTICULAR, label="network")
        b.set_xlabel("distance of the target from the shoulder [m]")
        b.set_ylabel("achieved w_m [N]")
        b.set_title("Held-out targets (w_m depends on the distance only)")
        b.legend()
        fig.suptitle(
            "An MLP from target point to posture (3-link arm, six actuators, 0.5 kg load), end point exact by construction",
            fontsize=11,
        )
        figures.save_figure(fig, path)
    print("wrote", path)


if __name__ == "__main__":
    main()
