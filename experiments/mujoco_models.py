"""Models written by others, through MJX: heat maps of w_m and w_r, force polygons, and pycapacity's view.

    pip install 'jaxime[models,peers]'
    python experiments/mujoco_models.py --out results [--quick]

Models: the myo-sim elbow (two joints, six muscles; TRIlong, BIClong and BICshort
span both), the gymnasium reacher (planar, two joint motors) and pusher (seven
joint motors). The elbow's task plane is normal to the mean of its two hinge
axes, with y up; the reacher moves in the world xy plane; the pusher's maps use
its 3-D force ellipsoid and its polygons the horizontal xy plane.
"""

import argparse
import json

import jax

jax.config.update("jax_enable_x64", True)

import jaxime


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="results")
    parser.add_argument("--quick", action="store_true", help="21 x 21 grids instead of 41 x 41")
    args = parser.parse_args()

    numbers = jaxime.figures.mujoco_model_figures(args.out, quick=args.quick)
    numbers.pop("captions")
    print(json.dumps(numbers, indent=1))

    # The same through the library's calls, for one posture of the elbow, its wrist held (inv_mass = 0):
    path = jaxime.figures.packaged_model("myoelbow")
    arm = jaxime.models.MujocoArm.from_mjcf(path, site="wrist", axes="xy", frame="plane")
    dyn, act = arm.evaluate(jax.numpy.array([0.6, 1.2]))  # (r_shoulder_elev, r_elbow_flex) [rad]
    ime = jaxime.extended_ime_from_dynamics(dyn, act)
    print(
        f"\nelbow at (0.6, 1.2): c_omp = {float(ime.c_omp):.4f}, w_m = {float(ime.w_m):.2f} N, w_r = {float(ime.w_r):.3f}"
    )


if __name__ == "__main__":
    main()
