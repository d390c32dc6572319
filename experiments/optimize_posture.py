"""Best-posture search against brute-force grids (every objective), and the best-achievable map.

    python experiments/optimize_posture.py --out results           # full size, a few minutes on 2 cores
    python experiments/optimize_posture.py --out results --quick   # coarse, under a minute or two

Writes ``posture_search_vs_grid.png`` and ``best_posture_map.png`` and prints the comparison:
for each case the search's optimum, the grid's best, their relative difference and the
wall time of each on this machine (warm, compilation reported apart).
"""

import argparse
import os

import jax

jax.config.update("jax_enable_x64", True)

import jaxime


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="results")
    parser.add_argument("--quick", action="store_true")
    args = parser.parse_args()
    os.makedirs(args.out, exist_ok=True)

    cmp = jaxime.figures.search_vs_grid_figure(os.path.join(args.out, "posture_search_vs_grid.png"), quick=args.quick)
    print(
        f"{'case':<17} {'objective':<15} {'Mp [kg]':>7} {'search':>13} {'grid best':>13} {'rel. diff':>10} {'search [s]':>10} {'grid [s]':>9} {'speed-up':>8} {'compile [s]':>11}"
    )
    for r in cmp["cases"]:
        mp = "inf" if r["inv_mass"] == 0 else f"{1 / r['inv_mass']:g}"
        print(
            f"{r['case']:<17} {r['objective']:<15} {mp:>7} {r['search']:13.8g} {r['grid']:13.8g} {r['gain']:10.2e} "
            f"{r['search_s']:10.4f} {r['grid_s']:9.3f} {r['grid_s'] / r['search_s']:8.0f} {r['compile_s']:11.1f}"
        )
    print(f"grids: 2-link {cmp['grid_2link']}^2 postures, 3-link {cmp['grid_3link']} values of q1 x 2 branches; "
          f"worst relative difference {cmp['worst_gain']:.2e} (>= -1e-3 required); median speed-up {cmp['speedup_median']:.0f}x")  # fmt: skip

    m = jaxime.figures.best_posture_map_figure(os.path.join(args.out, "best_posture_map.png"), quick=args.quick)
    for key in ("w_m", "force", "w_m_motors"):
        v = m[key]
        print(f"map {key:<11} {v['targets']} targets in {v['seconds_with_compile']:.1f} s (with compilation), max {v['max']:.4f} N, "
              f"converged {v['converged_fraction']:.0%}")  # fmt: skip
    print(f"best w_m, six actuators / three motors: {m['ratio_w_m']['min']:.3f} to {m['ratio_w_m']['max']:.3f} (mean {m['ratio_w_m']['mean']:.3f}); "
          f"quarter-turn symmetry of the w_m map: {m['w_m_quarter_turn_spread']:.1e}")  # fmt: skip
    print("wrote", os.path.join(args.out, "posture_search_vs_grid.png"), os.path.join(args.out, "best_posture_map.png"))


if __name__ == "__main__":
    main()
