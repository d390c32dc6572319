"""The extended IME from the DME (load mass 0) to the MFE (infinite load) at one posture.

python experiments/load_sweep.py --out results [--quick] [--q 0.765 1.567]
"""

import argparse
import os

import jaxime


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="results", help="folder for load_sweep.png and load_sweep.npz")
    parser.add_argument("--quick", action="store_true", help="fewer load masses")
    parser.add_argument("--q", type=float, nargs=2, default=(0.765, 1.567), metavar=("Q1", "Q2"), help="posture [rad]")
    args = parser.parse_args()
    os.makedirs(args.out, exist_ok=True)

    arm = jaxime.PlanarArm.paper_simulation()
    # The paper's two actuations with the same 2 N m budget; ratios are the second over the first.
    cases = list(jaxime.figures.paper_cases())
    out = jaxime.figures.load_sweep_figure(
        os.path.join(args.out, "load_sweep.png"),
        arm,
        cases,
        q=args.q,
        n=61 if args.quick else 241,
        drawn=(0.05, 0.2, 0.5, 2.0, float("inf")),
    )

    for case in cases:
        tag = case.key
        o = out[tag]
        print(f"{tag}: MFE w_m = {o['mfe_w_m_N']:.4f} N, DME w_m = {o['dme_w_m_m_s2']:.4f} m/s^2")
        print(
            f"  force space at 1e9 kg vs MFE: {o['mfe_vs_1e9kg_matrix']:.1e}; acceleration space at 1e-9 kg vs DME: "
            f"{o['dme_vs_1e-9kg_matrix']:.1e} (relative, ellipse matrix)"
        )
        print(
            f"  at the plotted ends: w_m within {o['mfe_vs_1e3kg_w_m']:.1e} (1e3 kg) and {o['dme_vs_1e-3kg_w_m']:.1e} (1e-3 kg)"
        )
    print(
        f"w_m ratio bi/conv: {out['ratio_w_m_at_mfe']:.3f} at the MFE end, {out['ratio_w_m_at_dme']:.3f} at the DME end"
    )
    print("wrote", os.path.join(args.out, "load_sweep.png"))


if __name__ == "__main__":
    main()
