"""Actuator design: the split of a 2 N m budget (mono 1, mono 2, bi) that maximises w_m over a task region.

    python experiments/actuator_design.py --out results [--quick]

Gradient design (through c_omp, Q and w_m) for the mean and the worst w_m over the region,
checked against the exact objective on a lattice of the simplex, and compared with the
conventional arm (1, 1) and the paper's equal split of the same budget. Writes
``actuator_design.png``. Also, in a few lines, the library calls themselves.
"""

import argparse
import os

import jax

jax.config.update("jax_enable_x64", True)

import jaxime


def fmt(x):
    return "(" + ", ".join(f"{v:.3f}" for v in x) + ")"


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="results")
    parser.add_argument("--quick", action="store_true")
    args = parser.parse_args()
    os.makedirs(args.out, exist_ok=True)

    d = jaxime.figures.design_figure(os.path.join(args.out, "actuator_design.png"), quick=args.quick)
    print(
        f"paper's arm, load {1 / d['inv_mass']:g} kg, {d['points']} task points, budget {d['budget']:g} N m, lattice of {d['lattice']} splits ({d['scan_s']:.1f} s)"
    )
    for kind in ("mean", "worst"):
        r = d[kind]
        print(f"{kind:>5} w_m: gradient {r['best']:.5f} N at {fmt(r['best_limits'])} | lattice {r['lattice_best']:.5f} at {fmt(r['lattice_best_limits'])} "
              f"| conventional (1, 1) {r['conventional_1_1']:.5f}, best conventional split {r['best_conventional']:.5f} at {fmt(r['best_conventional_split'])} "
              f"| equal split {r['paper_equal_split']:.5f} | design / conventional {r['ratio_to_conventional']:.3f} ({r['seconds_with_compile']:.1f} s)")  # fmt: skip

    # The same design in library calls, with the link lengths chosen too (same 2 m total):
    arm = jaxime.PlanarArm.paper_simulation()
    points = jaxime.optim.region_points(jaxime.figures.DESIGN_REGION, 5 if args.quick else 10)
    both = jaxime.optim.design_actuation(
        arm, [[1, 0, 1], [0, 1, 1]], 2.0, points=points, kind="worst", inv_mass=2.0, optimize_lengths=True
    )
    print(f"worst w_m with the lengths chosen too: {float(both.objective):.5f} N at limits ({', '.join(f'{v:.3f}' for v in both.limits)}) N m, "
          f"lengths ({', '.join(f'{v:.3f}' for v in both.lengths)}) m")  # fmt: skip
    print("wrote", os.path.join(args.out, "actuator_design.png"))


if __name__ == "__main__":
    main()
