"""Index maps over joint space and the workspace, force-ellipse fields, arms in a vertical plane and a gradient field.

    python experiments/workspace_maps.py --out results [--quick]

Change the arm, the actuations or the load below to study your own design; every map is one
compiled call over its whole grid.
"""

import argparse
import os
import time

import jaxime


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="results", help="folder for the PNG figures and their .npz numbers")
    parser.add_argument("--quick", action="store_true", help="coarser grids")
    args = parser.parse_args()
    os.makedirs(args.out, exist_ok=True)
    n = 64 if args.quick else 200

    # The paper's simulation arm (Table I) and its two actuations with the same 2 N m budget.
    arm = jaxime.PlanarArm.paper_simulation()
    # The paper's two actuations with the same 2 N m budget; ratios are the second over the first.
    cases = list(jaxime.figures.paper_cases())
    inv_mass = 2.0  # the paper's load, Mp = 0.5 kg

    t0 = time.perf_counter()
    js = jaxime.figures.joint_space_figure(os.path.join(args.out, "joint_space_maps.png"), arm, cases, inv_mass, n=n)
    ws = jaxime.figures.workspace_figure(
        os.path.join(args.out, "workspace_maps.png"), arm, cases, inv_mass, n=n + n // 5
    )
    ef = jaxime.figures.ellipse_field_figure(os.path.join(args.out, "ellipse_field.png"), arm, cases, inv_mass)

    # The same arm in a vertical plane, pushing on a fixed object, with a 12 N m budget.
    vertical = jaxime.PlanarArm.paper_simulation(gravity=(0.0, -9.81))
    strong = jaxime.figures.paper_cases(scale=6.0)  # conventional (6, 6 N m), bi-articular (3 x 4 N m)
    vp = jaxime.figures.vertical_plane_figure(
        os.path.join(args.out, "vertical_plane.png"), vertical, strong, n=n + n // 5
    )

    # A 3-link arm with three mono-, two bi- and one tri-articular actuator: jax.grad of w_m over (q2, q3).
    arm3 = jaxime.planar.three_link_arm()
    gr = jaxime.figures.gradient_figure(
        os.path.join(args.out, "gradient_map.png"), arm3, jaxime.planar.animal_actuation(0.5), inv_mass, n=n // 2
    )

    # A 3-link arm in a vertical plane, one motor per joint, end point held: what holding itself costs,
    # each end point at the best posture of its self-motion manifold, in both readings of a redundant arm.
    arm_v = jaxime.PlanarArm.create([0.4, 0.35, 0.25], masses=[1.0, 0.8, 0.5], gravity=(0.0, -9.81))
    motors = jaxime.Actuation.conventional((6.0, 4.0, 2.0))
    ho = jaxime.figures.holding_figure(
        os.path.join(args.out, "holding_3link.png"),
        arm_v,
        motors,
        n=24 if args.quick else 64,
        samples=24 if args.quick else 96,
    )
    seconds = time.perf_counter() - t0

    r = js["ratio_w_m"]
    print(f"w_m ratio bi/conv over joint space: mean {r['mean']:.3f}, min {r['min']:.3f}, max {r['max']:.3f}")
    print(
        f"indices change along q1 by {js['q1_spread_rel']:.1e} and between q2 and -q2 by {js['q2_odd_part_rel']:.1e} (relative)"
    )
    print(
        f"workspace: the two elbow branches agree to {ws['branch_max_rel_diff']:.1e}; w_m ratio mean {ws['ratio_w_m']['mean']:.3f}"
    )
    print(
        f"ellipse inside the polygon at every point: {all(ef[k]['min_inradius_minus_w_m'] >= 0 for k in ('conventional', 'bi-articular'))}"
    )
    b = vp["best_branch"]
    print(
        f"vertical plane: holds itself on {100 * b['conventional_holds_fraction']:.0f}% (conventional) and "
        f"{100 * b['biarticular_holds_fraction']:.0f}% (bi-articular) of the workspace"
    )
    print(f"gradient: a step along jax.grad raises w_m at {100 * gr['uphill_fraction']:.1f}% of the grid points")
    r = ho["ratio_dynamic_over_min_norm"]
    print(f"3-link arm holding itself: r^2 at the best posture up to {ho['holding_at_best_posture']['max']:.2f}, at the worst up to "
          f"{ho['holding_worst_posture']['max']:.2f}; dynamic / min-norm w_m {r['min']:.2f} to {r['max']:.2f}")  # fmt: skip
    print(f"wrote 6 figures to {args.out} in {seconds:.1f} s")


if __name__ == "__main__":
    main()
