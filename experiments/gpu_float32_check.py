"""How far float32 strays from float64 on this device, flat program against batched one.

For the benchmark's 3-link arm (``experiments/versions_side_by_side.py``: 6 actuators, no
gravity; random postures, velocities and loads), the extended IME in float32 through ``extended_ime`` (flat for large batches) and through
``extended_ime_from_dynamics`` (the batched program), each against float64: per posture, the largest
error of the shape matrix relative to its largest entry, and that posture's conditioning
(``sigma_max / sigma_min`` of the float64 shape matrix).

    python experiments/gpu_float32_check.py [--n 4096] [--same-inputs]
"""

import argparse

import jax
import jax.numpy as jnp
import numpy as np

jax.config.update("jax_enable_x64", True)

import jaxime  # noqa: E402
from jaxime.planar import dynamics  # noqa: E402


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--n", type=int, default=4096)
    p.add_argument("--same-inputs", action="store_true", help="the float64 reference on the float32-rounded inputs")
    args = p.parse_args()
    rng = np.random.default_rng(0)
    arm = jaxime.PlanarArm.create([0.4, 0.35, 0.25], [1.5, 1.0, 0.5])
    A = np.array([[1, 0, 0, 1, 0, 1], [0, 1, 0, 1, 1, 1], [0, 0, 1, 0, 1, 1]], float)
    act = jaxime.Actuation.create(A, np.array([1.0, 1.0, 0.8, 0.6, 0.6, 0.4]))
    n = args.n
    q, qd = rng.uniform(-np.pi, np.pi, (n, 3)), rng.normal(size=(n, 3))
    im = rng.choice([0.0, 0.5, 4.0], n)
    f32 = lambda t: jax.tree_util.tree_map(lambda x: jnp.asarray(x, jnp.float32), t)
    if args.same_inputs:  # the float64 reference gets the very inputs float32 sees
        f64 = lambda t: jax.tree_util.tree_map(lambda x: jnp.asarray(x, jnp.float64), t)
        arm, act, q, qd, im = f64(f32((arm, act, q, qd, im)))
    print("device", jax.devices()[0].device_kind, "postures", n)
    for reading in ("min-norm", "dynamic"):
        want = jaxime.extended_ime(arm, act, q, qd, im, redundancy=reading)
        arm32, act32, q32, qd32, im32 = f32((arm, act, q, qd, im))
        flat = jaxime.extended_ime(arm32, act32, q32, qd32, im32, redundancy=reading)
        batched = jaxime.extended_ime_from_dynamics(dynamics(arm32, q32, qd32), act32, im32, redundancy=reading)
        b = np.asarray(want.shape_matrix)
        keep = ~np.asarray(want.empty) & np.all(np.isfinite(b), (-1, -2))
        b = b[keep]
        size = np.max(np.abs(b), (-1, -2))
        sv = np.linalg.svd(b, compute_uv=False)
        cond = sv[:, 0] / np.maximum(sv[:, -1], 1e-300)
        for name, got in (("flat", flat), ("batched", batched)):
            a = np.asarray(got.shape_matrix, float)[keep]
            rel = np.max(np.abs(a - b), (-1, -2)) / size
            worst = int(np.argmax(rel))
            print(
                f"{reading:9s} {name:8s} max rel {rel.max():.2e}  median {np.median(rel):.2e}  "
                f"over 1e-4: {int(np.sum(rel > 1e-4))} of {keep.sum()}  worst posture's cond {cond[worst]:.2e}  "
                f"rel/cond at the worst {rel[worst] / cond[worst]:.2e}",
                flush=True,
            )


if __name__ == "__main__":
    main()
