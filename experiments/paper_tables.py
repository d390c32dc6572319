"""The paper's arms: indices at its postures, and Fig. 3 (torque sets with their inscribed ellipses).

python experiments/paper_tables.py --out results
"""

import argparse
import os

import jax

jax.config.update("jax_enable_x64", True)

import jaxime


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="results")
    args = parser.parse_args()
    os.makedirs(args.out, exist_ok=True)

    tables = jaxime.figures.paper_tables()
    print(f"{'posture':<20} {'actuation':<32} {'c_omp':>7} {'w_v':>7} {'w_m':>7} {'w_r':>7} {'inradius':>8}")
    for r in tables["experiment"]:
        print(
            f"{r['posture']:<20} {r['actuation']:<32} {r['c_omp']:7.4f} {r['w_v']:7.3f} {r['w_m']:7.3f} {r['w_r']:7.3f} {r['inradius']:8.3f}"
        )

    # The same numbers from the library's two calls, for one case:
    arm = jaxime.PlanarArm.paper_experiment()
    act = jaxime.Actuation.biarticular((0.2, 0.2, 0.2))
    ime = jaxime.extended_ime(arm, act, jax.numpy.array([0.765, 1.567]))
    poly = jaxime.force_polytope(arm, act, jax.numpy.array([0.765, 1.567]))
    print("\nbi-articular at (0.765, 1.567): w_m =", float(ime.w_m), "N, polygon inradius =", float(poly.inradius), "N")

    path = os.path.join(args.out, "fig3_torque_sets.png")
    jaxime.figures.torque_sets_figure(path)
    print("wrote", path)


if __name__ == "__main__":
    main()
