"""Simulate the paper's arms in MJX and check the forces against the force polygon and the extended IME.

Set-up 1 (Section III): a point load rides on the end point; MJX's forward
dynamics gives its acceleration, so the force on it, F = Mp (xdd - gravity).
Set-up 2 (Section IV): a stiff constraint holds the end point; the arm settles
and the constraint's force is the sensor reading.

    python experiments/verify.py [--quick] [--out results/verify]

The same runs as ``jaxime verify``; edit the last block to check your own arm.
"""

import argparse
import os
import time

import jax

jax.config.update("jax_enable_x64", True)  # the checks are exact to ~1e-13 in float64

import numpy as np

import jaxime

parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
parser.add_argument("--quick", action="store_true")
parser.add_argument("--out", default=os.path.join("results", "verify"))
args = parser.parse_args()
os.makedirs(args.out, exist_ok=True)

# The paper's arms and the redundant arm: every case in one table per set-up.
load = jaxime.sim.verify_load(quick=args.quick)
for r in load.rows:
    print(
        f"load    {r.arm:<16} {r.case:<20} {r.actuation:<30} {r.reading:<9} max rel. error {r.max_rel_error:.1e}  (on the ellipse: {r.max_ellipse_error:.1e})"
    )
sensor = jaxime.sim.verify_sensor(quick=args.quick)
for r in sensor.rows:
    print(f"sensor  {r.arm:<16} {r.posture:<20} {r.actuation:<32} max rel. error {r.max_rel_error:.1e}")
figures = [jaxime.figures.load_forces_figure(load, os.path.join(args.out, "load_fig5.png"))]
figures += jaxime.figures.sensor_forces_figures(sensor, args.out) + jaxime.figures.actuator_torques_figures(
    sensor, args.out
)
print("figures:", *figures)

# Your own arm: a vertical-plane arm with a strong bi-articular actuator, moving, carrying 1.5 kg.
arm = jaxime.PlanarArm.create([0.3, 0.25], [1.2, 0.6], gravity=(0.0, -9.81))
act = jaxime.Actuation.create([[1.0, 0.0, 1.0], [0.0, 1.0, 1.0]], limits=[3.0, 2.0, 4.0])
r = jaxime.sim.check_load(arm, act, q=[[0.4, 1.2], [-0.3, 2.0]], qd=[[0.0, 0.0], [2.0, -1.0]], load_mass=[1.5])
print(f"own arm: {int(r.valid.sum())} commands, max rel. error {r.rel_error.max():.1e}")

# Throughput of set-up 1: one compiled call over a batch of commands.
sim = jaxime.sim.mjx_arm(arm, act, load_mass=1.5)
rng = np.random.default_rng(0)
n = 1 << 14
q, qd, ctrl = rng.uniform(-3, 3, (n, 2)), rng.normal(size=(n, 2)), rng.uniform(-3, 3, (n, 3)).clip(act.lower, act.upper)
jaxime.sim.simulate_load_forces(sim, q, qd, ctrl).force.block_until_ready()  # compile
t = time.perf_counter()
jaxime.sim.simulate_load_forces(sim, q, qd, ctrl).force.block_until_ready()
print(f"set-up 1 throughput: {n / (time.perf_counter() - t):.3g} commands/s on {jax.devices()[0].device_kind}")
