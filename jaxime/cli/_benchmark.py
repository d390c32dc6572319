"""Throughput of jaxime's evaluators on this machine, side by side with numpy and pycapacity.

For each workload: postures (or commands, targets) per second after
compilation, the compile time, and the peak memory, printed as a table (ratios
to the workload's baseline) and optionally written as JSON. Grids are built
inside the compiled function from 1-D axes, so no input transfer is timed.

    python experiments/benchmark.py                 # CPU, default sizes (a few minutes)
    python experiments/benchmark.py --quick         # seconds
    python experiments/benchmark.py --device gpu --json gpu.json
    python experiments/benchmark.py --sizes grid2=2048,sweep=1e9 --only ime2,sweep

Timings are the best of ``--repeat`` runs (the median is in the JSON). On a
shared machine compare ratios taken in the same run, not absolute numbers.
"""

import argparse
import dataclasses
import json
import math
import os
import platform
import statistics
import sys
import time
import tracemalloc

import numpy as np

DEFAULT_SIZES = {
    "cpu": dict(
        poly3=4096,
        pyc3=200,
        copy=1 << 26,
        grid2=1024,
        scat2=1 << 20,
        np2=1024,
        pyc=2000,
        grid3=64,
        scat3=1 << 18,
        masses=4,
        grid3m=40,
        poly2=512,
        grad2=512,
        grad3=32,
        mjx=4096,
        targets=64,
        sweep=1e8,
    ),
    "gpu": dict(
        poly3=1 << 20,
        pyc3=200,
        copy=1 << 28,
        grid2=16384,
        scat2=1 << 28,
        np2=512,
        pyc=2000,
        grid3=384,
        scat3=1 << 26,
        masses=8,
        grid3m=192,
        poly2=4096,
        grad2=8192,
        grad3=256,
        mjx=1 << 19,
        targets=4096,
        sweep=1e9,
    ),
    "quick": dict(
        poly3=256,
        pyc3=20,
        copy=1 << 20,
        grid2=128,
        scat2=1 << 14,
        np2=64,
        pyc=100,
        grid3=12,
        scat3=1 << 11,
        masses=2,
        grid3m=8,
        poly2=64,
        grad2=64,
        grad3=8,
        mjx=64,
        targets=8,
        sweep=1e5,
    ),
}
WORKLOADS = ("bandwidth", "ime2", "ime3", "polytope2", "polytope3", "grad", "mjx", "optimize", "sweep")


# --------------------------------------------------------------------------- timing


def _time_jax(fn, args, repeat):
    import jax

    t0 = time.perf_counter()
    compiled = jax.jit(fn).lower(*args).compile()
    compile_s = time.perf_counter() - t0
    peak = None
    try:
        m = compiled.memory_analysis()
        peak = int(m.temp_size_in_bytes + m.argument_size_in_bytes + m.output_size_in_bytes - m.alias_size_in_bytes)
    except Exception:  # not every backend reports it
        pass
    flops = bytes_accessed = None
    try:  # XLA's own count of the whole program: per posture, the floors of PERFORMANCE.md
        cost = compiled.cost_analysis()
        cost = cost[0] if isinstance(cost, (list, tuple)) else cost
        flops, bytes_accessed = cost.get("flops"), cost.get("bytes accessed")
    except Exception:
        pass
    t0 = time.perf_counter()
    jax.block_until_ready(compiled(*args))
    first_s = time.perf_counter() - t0
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        jax.block_until_ready(compiled(*args))
        times.append(time.perf_counter() - t0)
    return dict(
        best_s=min(times),
        median_s=statistics.median(times),
        compile_s=compile_s,
        first_run_s=first_s,
        peak_bytes=peak,
        xla_flops=flops,
        xla_bytes=bytes_accessed,
    )


def _time_numpy(fn, repeat):
    tracemalloc.start()
    fn()
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return dict(
        best_s=min(times), median_s=statistics.median(times), compile_s=None, first_run_s=None, peak_bytes=int(peak)
    )


# --------------------------------------------------------------------------- numpy references


def np_dynamics(lengths, masses, com, inertia, q):
    """``J (P, 2, N)`` and ``M (P, N, N)`` of a planar arm, batched numpy (centre-of-mass Jacobians)."""
    n = q.shape[-1]
    phi = np.cumsum(q, -1)
    c, s = np.cos(phi), np.sin(phi)
    ex, ey = -lengths * s, lengths * c  # d(link k's tip)/d(phi_k)
    J = np.stack([np.cumsum(ex[..., ::-1], -1)[..., ::-1], np.cumsum(ey[..., ::-1], -1)[..., ::-1]], -2)
    M = np.zeros(q.shape[:-1] + (n, n), q.dtype)
    for i in range(n):
        jc = np.zeros(q.shape[:-1] + (2, n), q.dtype)
        for j in range(i + 1):
            jc[..., 0, j] = -com[i] * s[..., i] + ex[..., j:i].sum(-1)
            jc[..., 1, j] = com[i] * c[..., i] + ey[..., j:i].sum(-1)
        M += masses[i] * np.einsum("...ki,...kj->...ij", jc, jc)
        M[..., : i + 1, : i + 1] += inertia[i]
    return J, M


def np_batched_indices(consts, q, inv_mass):
    """Indices by batched ``np.linalg`` over the grid: ``Q = J^T + beta M J^+``, ``svd(R Q)``."""
    J, M = np_dynamics(consts["lengths"], consts["masses"], consts["com"], consts["inertia"], q)
    JT = np.swapaxes(J, -1, -2)
    j_pinv = JT @ np.linalg.inv(J @ JT)
    Q = JT + inv_mass * (M @ j_pinv)
    sv = np.linalg.svd(consts["R"] @ Q, compute_uv=False)
    return 1 / (sv[..., 0] * sv[..., 1]), 1 / sv[..., 0], sv[..., 1] / sv[..., 0]


def np_closed_form_indices(k, q2, beta):
    """The 2-link closed form of ``jaxime.planar2_indices``, elementwise numpy (``beta > 0``)."""
    c2, s2 = np.cos(q2), np.sin(q2)
    l1, l2 = k["l1"], k["l2"]
    a = k["a_g"] + beta * k["a_m"]
    d = k["d_g"] + beta * k["d_m"]
    hc = (k["h_g"] + beta * k["h_m"]) * c2
    det_k = d * (a - d) - hc * hc
    l2c, l2s = l2 * c2, l2 * s2
    u = a - d + hc
    w11, w12, w21, w22 = u * l2c - (d + hc) * l1, u * l2s, hc * l2c - d * l1, hc * l2s
    z11, z12 = k["r11"] * w11 + k["r12"] * w21, k["r11"] * w12 + k["r12"] * w22
    z21, z22 = k["r22"] * w21, k["r22"] * w22
    zmax = 0.5 * (np.hypot(z11 + z22, z21 - z12) + np.hypot(z11 - z22, z21 + z12))
    s = np.abs(k["l1l2"] * s2)
    p = det_k * k["sqrt_det_e"]
    return s / p, s / zmax, p * s / (zmax * zmax)


def _np_constants(arm, act, dtype):
    import jaxime
    from jaxime.planar import _closed_form as _planar2

    c = _planar2._constants(arm, act, "min-norm")
    k = {f.name: np.asarray(getattr(c, f.name), dtype) for f in dataclasses.fields(c)}
    k = {name: v for name, v in k.items() if v.ndim == 0}
    E = np.asarray(jaxime.torque_ellipse(act).weight, np.float64)
    k["R"] = np.linalg.cholesky(E).T.astype(dtype)  # E = R^T R
    for name in ("lengths", "masses", "com", "inertia"):
        k[name] = np.asarray(getattr(arm, name), dtype)
    return k


# --------------------------------------------------------------------------- workloads


def _axes(n, dtype):
    """``n`` angles in ``[-pi, pi)``, offset half a step so no grid point is exactly singular."""
    import jax.numpy as jnp

    step = 2 * math.pi / n
    return jnp.asarray(-math.pi + step * (np.arange(n) + 0.5), dtype)


def _scattered(n, dtype, joints=2):
    """``n`` postures distinct in every joint (integer Weyl sequences), made on the device."""
    import jax
    import jax.numpy as jnp

    k = jax.lax.iota(jnp.uint32, n)
    mults = (2654435761, 2246822519, 3266489917)[:joints]
    u = [(k * jnp.uint32(a)).astype(dtype) * (2 * math.pi / 2**32) - math.pi for a in mults]
    return jnp.stack(u, -1)


def _grid(*axes):
    import jax.numpy as jnp

    return jnp.stack(jnp.meshgrid(*axes, indexing="ij"), -1)


def _row(rows, workload, impl, count, unit, t, note="", baseline=False, extrapolated=False):
    rate = count / t["best_s"]
    rows.append(
        dict(
            workload=workload,
            impl=impl,
            count=int(count),
            unit=unit,
            rate=rate,
            baseline=baseline,
            extrapolated=extrapolated,
            note=note,
            **t,
        )
    )
    _print_row(rows[-1])


def _print_row(r):
    peak = "" if r["peak_bytes"] is None else f"{r['peak_bytes'] / 2**20:9.1f}"
    comp = "" if r["compile_s"] is None else f"{r['compile_s']:7.2f}"
    first = "" if r.get("first_run_s") is None else f"{r['first_run_s']:7.3f}"
    print(
        f"  {r['workload']:<14} {r['impl']:<36} {r['count']:>12,d} {r['rate']:>11.3e} {comp:>8} {first:>8} {peak:>10}  "
        f"{r['note']}",
        flush=True,
    )


def bandwidth(rows, cfg, jnp, jax, jaxime):
    """Memory bandwidth as XLA sees it: ``y = x + 1`` over a large array (bytes read plus written)."""
    n = cfg.sizes["copy"]
    x = jnp.ones(n, cfg.dtype)
    t = _time_jax(lambda x: x + 1, (x,), cfg.repeat)
    nbytes = 2 * n * x.dtype.itemsize
    _row(
        rows,
        "bandwidth",
        "x + 1 (read + write)",
        nbytes,
        "bytes",
        t,
        f"{nbytes / 2**30:.2f} GiB moved per run",
        baseline=True,
    )
    t = _time_jax(lambda: jax.lax.iota(cfg.dtype, n) * 3, (), cfg.repeat)
    nbytes = n * x.dtype.itemsize
    _row(
        rows,
        "bandwidth",
        "3 * iota (write only)",
        nbytes,
        "bytes",
        t,
        f"{nbytes / 2**30:.2f} GiB written per run: the floor of an output-bound grid",
    )


def ime2(rows, cfg, jnp, jax, jaxime):
    arm, act = jaxime.PlanarArm.paper_simulation(dtype=cfg.dtype), jaxime.Actuation.biarticular(dtype=cfg.dtype)
    n, beta = cfg.sizes["grid2"], 2.0
    ax = _axes(n, cfg.dtype)
    b = jnp.asarray(beta, cfg.dtype)

    def generic(a1, a2, im):
        r = jaxime.extended_ime(arm, act, _grid(a1, a2), inv_mass=im)
        return r.w_v, r.w_m, r.w_r

    def special(a1, a2, im):
        r = jaxime.planar2_indices(arm, act, _grid(a1, a2), inv_mass=im)
        return r.w_v, r.w_m, r.w_r

    note = f"{n}x{n} grid, inv_mass={beta}"
    nn = n * n
    npn = min(cfg.sizes["np2"], n)
    k = _np_constants(arm, act, cfg.np_dtype)
    axn = np.asarray(_axes(npn, cfg.dtype))
    qn = np.stack(np.meshgrid(axn, axn, indexing="ij"), -1).reshape(-1, 2)
    _row(
        rows,
        "ime2-grid",
        "numpy batched linalg (inv, svd)",
        npn * npn,
        "postures",
        _time_numpy(lambda: np_batched_indices(k, qn, beta), min(cfg.repeat, 2)),
        f"{npn}x{npn} grid",
        baseline=True,
    )
    q2g = np.ascontiguousarray(qn[:, 1])
    _row(
        rows,
        "ime2-grid",
        "numpy closed form, elementwise",
        npn * npn,
        "postures",
        _time_numpy(lambda: np_closed_form_indices(k, q2g, beta), cfg.repeat),
        f"{npn}x{npn} grid",
    )
    _row(
        rows,
        "ime2-grid",
        "jaxime extended_ime (generic)",
        nn,
        "postures",
        _time_jax(generic, (ax, ax, b), cfg.repeat),
        note,
    )
    _row(
        rows,
        "ime2-grid",
        "jaxime planar2_indices",
        nn,
        "postures",
        _time_jax(special, (ax, ax, b), cfg.repeat),
        note + "; q1-free terms hoisted by XLA",
    )
    _pycapacity(rows, cfg, jaxime, "ime2-grid", nn)

    # Postures with distinct q2 everywhere: nothing to hoist, every posture pays full price.
    ns = cfg.sizes["scat2"]

    def generic_s(im):
        r = jaxime.extended_ime(arm, act, _scattered(ns, cfg.dtype), inv_mass=im)
        return r.w_v, r.w_m, r.w_r

    def special_s(im):
        r = jaxime.planar2_indices(arm, act, _scattered(ns, cfg.dtype), inv_mass=im)
        return r.w_v, r.w_m, r.w_r

    nps = npn * npn
    qs = np.asarray(_scattered(nps, cfg.dtype))
    q2s = np.ascontiguousarray(qs[:, 1])
    _row(
        rows,
        "ime2-scattered",
        "numpy batched linalg (inv, svd)",
        nps,
        "postures",
        _time_numpy(lambda: np_batched_indices(k, qs, beta), min(cfg.repeat, 2)),
        "distinct postures",
        baseline=True,
    )
    _row(
        rows,
        "ime2-scattered",
        "numpy closed form, elementwise",
        nps,
        "postures",
        _time_numpy(lambda: np_closed_form_indices(k, q2s, beta), cfg.repeat),
        "distinct postures",
    )
    _row(
        rows,
        "ime2-scattered",
        "jaxime extended_ime (generic)",
        ns,
        "postures",
        _time_jax(generic_s, (b,), cfg.repeat),
        "distinct postures made on device",
    )
    _row(
        rows,
        "ime2-scattered",
        "jaxime planar2_indices",
        ns,
        "postures",
        _time_jax(special_s, (b,), cfg.repeat),
        "distinct postures made on device",
    )


def _pycapacity(rows, cfg, jaxime, workload, total, polytope=False):
    try:
        import pycapacity.robot as pyc
    except ImportError:
        print(f"  {workload:<14} pycapacity not installed: skipped")
        return
    n = cfg.sizes["pyc"]
    rng = np.random.default_rng(0)
    q = rng.uniform(-math.pi, math.pi, (n, 2))
    arm = jaxime.PlanarArm.paper_simulation()
    J = np.asarray(jaxime.planar.jacobian(arm, q), np.float64)
    t_max = np.array([1.0, 1.0])
    if polytope:
        fn = lambda: [pyc.force_polytope(J[i], t_max, -t_max) for i in range(n)]  # noqa: E731
        impl = "pycapacity force_polytope loop"
    else:
        fn = lambda: [pyc.force_ellipsoid(J[i], t_max) for i in range(n)]  # noqa: E731
        impl = "pycapacity force_ellipsoid loop"
    t = _time_numpy(fn, max(1, cfg.repeat // 2))
    _row(
        rows,
        workload,
        impl,
        n,
        "postures",
        t,
        f"A = I, inv_mass = 0, float64, {n} postures (rate applies to any grid size)",
        extrapolated=True,
    )


def ime3(rows, cfg, jnp, jax, jaxime):
    arm = jaxime.PlanarArm.create([0.4, 0.35, 0.25], [1.5, 1.0, 0.5], dtype=cfg.dtype)
    a = [[1, 0, 0, 1, 0, 1], [0, 1, 0, 1, 1, 1], [0, 0, 1, 0, 1, 1]]
    act = jaxime.Actuation.create(np.array(a, float), np.array([1.0, 1.0, 0.8, 0.6, 0.6, 0.4]), dtype=cfg.dtype)
    n = cfg.sizes["grid3"]
    ax = _axes(n, cfg.dtype)
    b = jnp.asarray(2.0, cfg.dtype)

    def generic(a1, a2, a3, im):
        r = jaxime.extended_ime(arm, act, _grid(a1, a2, a3), inv_mass=im)
        return r.w_v, r.w_m, r.w_r

    npn = min(n, 32)
    axn = np.asarray(_axes(npn, cfg.dtype))
    qn = np.stack(np.meshgrid(axn, axn, axn, indexing="ij"), -1).reshape(-1, 3)
    k = _np_constants_any(arm, act, cfg.np_dtype)
    _row(
        rows,
        "ime3-grid",
        "numpy batched linalg (inv, svd)",
        npn**3,
        "postures",
        _time_numpy(lambda: np_batched_indices(k, qn, 2.0), cfg.repeat),
        f"{npn}^3 grid",
        baseline=True,
    )
    _row(
        rows,
        "ime3-grid",
        "jaxime extended_ime (generic)",
        n**3,
        "postures",
        _time_jax(generic, (ax, ax, ax, b), cfg.repeat),
        f"{n}^3 grid, 6 actuators, inv_mass=2",
    )

    ns = cfg.sizes["scat3"]

    def scattered(im):
        r = jaxime.extended_ime(arm, act, _scattered(ns, cfg.dtype, 3), inv_mass=im)
        return r.w_v, r.w_m, r.w_r

    _row(
        rows,
        "ime3-scattered",
        "jaxime extended_ime (generic)",
        ns,
        "postures",
        _time_jax(scattered, (b,), cfg.repeat),
        f"{ns} postures distinct in every joint, 6 actuators, inv_mass=2",
        baseline=True,
    )

    nm, km = cfg.sizes["grid3m"], cfg.sizes["masses"]
    axm = _axes(nm, cfg.dtype)
    masses = jnp.linspace(0, 4, km, dtype=cfg.dtype)

    def with_mass(a1, a2, a3, ims):
        r = jaxime.extended_ime(arm, act, _grid(a1, a2, a3)[..., None, :], inv_mass=ims)
        return r.w_v, r.w_m, r.w_r

    _row(
        rows,
        "ime3-mass",
        "jaxime extended_ime (generic)",
        nm**3 * km,
        "postures",
        _time_jax(with_mass, (axm, axm, axm, masses), cfg.repeat),
        f"{nm}^3 grid x {km} inv_mass in [0, 4]",
        baseline=True,
    )


def _np_constants_any(arm, act, dtype):
    import jaxime

    E = np.asarray(jaxime.torque_ellipse(act).weight, np.float64)
    k = {"R": np.linalg.cholesky(E).T.astype(dtype)}
    for name in ("lengths", "masses", "com", "inertia"):
        k[name] = np.asarray(getattr(arm, name), dtype)
    return k


def polytope2(rows, cfg, jnp, jax, jaxime):
    arm, act = jaxime.PlanarArm.paper_simulation(dtype=cfg.dtype), jaxime.Actuation.biarticular(dtype=cfg.dtype)
    n = cfg.sizes["poly2"]
    ax = _axes(n, cfg.dtype)
    b = jnp.asarray(2.0, cfg.dtype)

    def generic(a1, a2, im):
        p = jaxime.force_polytope(arm, act, _grid(a1, a2), inv_mass=im)
        return p.vertices, p.inradius

    def generic_s(im):
        p = jaxime.force_polytope(arm, act, _scattered(n * n, cfg.dtype), inv_mass=im)
        return p.vertices, p.inradius

    def inradius(a1, a2, im):
        return jaxime.planar2_indices(arm, act, _grid(a1, a2), inv_mass=im).inradius

    def inradius_s(im):
        return jaxime.planar2_indices(arm, act, _scattered(n * n, cfg.dtype), inv_mass=im).inradius

    _row(
        rows,
        "polytope2",
        "jaxime force_polytope (vertices+r)",
        n * n,
        "postures",
        _time_jax(generic, (ax, ax, b), cfg.repeat),
        f"{n}x{n} grid, inv_mass=2",
        baseline=True,
    )
    _row(
        rows,
        "polytope2",
        "jaxime force_polytope (vertices+r)",
        n * n,
        "postures",
        _time_jax(generic_s, (b,), cfg.repeat),
        "distinct postures made on device",
    )
    _row(
        rows,
        "polytope2",
        "jaxime planar2_indices (inradius)",
        n * n,
        "postures",
        _time_jax(inradius, (ax, ax, b), cfg.repeat),
        f"{n}x{n} grid",
    )
    _row(
        rows,
        "polytope2",
        "jaxime planar2_indices (inradius)",
        n * n,
        "postures",
        _time_jax(inradius_s, (b,), cfg.repeat),
        "distinct postures made on device",
    )
    _pycapacity(rows, cfg, jaxime, "polytope2", n * n, polytope=True)


def _arm7(jaxime, dtype, n, seed=0):
    """``(dyn, effort, name)``: ``n`` postures of the Panda (``example_robot``), else a random 7-DOF ``Dynamics``."""
    rng = np.random.default_rng(seed)
    try:
        import jaxime.models

        arm = jaxime.models.ChainArm.from_urdf(jaxime.models.example_robot("panda"), link="panda_hand_tcp", axes="xyz")
        lo, hi = np.asarray(arm.joint_ranges, float).T
        q = lo + (hi - lo) * rng.random((n, 7))
        dyn = arm.dynamics(q)
        effort = np.asarray(arm.effort, float)
        name = "Panda (example-robot-data)"
    except (ImportError, ValueError):
        J = rng.normal(size=(n, 3, 7)) * 0.3
        dyn = jaxime.Dynamics.create(J, bias=rng.normal(size=(n, 7)) * 5.0)
        effort = rng.uniform(10.0, 80.0, 7)
        name = "random 7-DOF Dynamics"
    dyn = jaxime.Dynamics.create(np.asarray(dyn.jacobian, dtype), bias=np.asarray(dyn.bias, dtype))
    return dyn, effort, name


def polytope3(rows, cfg, jnp, jax, jaxime):
    """The exact 3-D force polytope of a 7-DOF box-actuated arm (case (b): ``A = I``, effort limits,
    held end point, gravity torque as the bias), batched on the device, against pycapacity's
    ``robot.force_polytope`` one posture at a time on the same ``J`` and bias."""
    n = cfg.sizes["poly3"]
    dyn, effort, name = _arm7(jaxime, cfg.np_dtype, n)
    e = effort.astype(cfg.np_dtype)
    act = jaxime.Actuation.create(np.eye(7, dtype=cfg.np_dtype), lower=-e, upper=e)

    def full(J, bias):
        p = jaxime.force_polytope_from_dynamics(jaxime.Dynamics.create(J, bias=bias), act, 0.0)
        return p.vertices, p.vertex_mask, p.normals, p.offsets, p.inradius

    def inradius(J, bias):
        return jaxime.force_polytope_from_dynamics(jaxime.Dynamics.create(J, bias=bias), act, 0.0).inradius

    args = (jnp.asarray(dyn.jacobian), jnp.asarray(dyn.bias))
    t = _time_jax(full, args, cfg.repeat)
    note = f"{name}, {n} postures, held, gravity bias"
    _row(rows, "polytope3", "jaxime force polytope 3-D (V+H+r)", n, "postures", t, note, baseline=True)
    t = _time_jax(inradius, args, cfg.repeat)
    note = "the same, inradius only"
    _row(rows, "polytope3", "jaxime force polytope 3-D (inradius)", n, "postures", t, note)
    try:
        import pycapacity.robot as pyc
    except ImportError:
        print(f"  {'polytope3':<14} pycapacity not installed: skipped")
        return
    k = min(n, cfg.sizes["pyc3"])
    J, bias = np.asarray(dyn.jacobian, np.float64)[:k], np.asarray(dyn.bias, np.float64)[:k]
    fn = lambda: [pyc.force_polytope(J[i], effort, -effort, bias[i]) for i in range(k)]  # noqa: E731
    t = _time_numpy(fn, max(1, cfg.repeat // 2))
    note = f"{name}, vertices only, float64, {k} postures (rate applies to any count)"
    _row(rows, "polytope3", "pycapacity force_polytope loop", k, "postures", t, note, extrapolated=True)


def grad(rows, cfg, jnp, jax, jaxime):
    arm, act = jaxime.PlanarArm.paper_simulation(dtype=cfg.dtype), jaxime.Actuation.biarticular(dtype=cfg.dtype)
    n = cfg.sizes["grad2"]
    ax = _axes(n, cfg.dtype)
    b = jnp.asarray(2.0, cfg.dtype)

    def per_posture_grad(index):
        def f(a1, a2, im):
            return jax.grad(lambda q: jnp.sum(index(q, im)))(_grid(a1, a2))

        return f

    generic = per_posture_grad(lambda q, im: jaxime.extended_ime(arm, act, q, inv_mass=im).w_m)
    special = per_posture_grad(lambda q, im: jaxime.planar2_indices(arm, act, q, inv_mass=im).w_m)
    _row(
        rows,
        "grad2-grid",
        "jax.grad extended_ime w_m",
        n * n,
        "postures",
        _time_jax(generic, (ax, ax, b), cfg.repeat),
        f"{n}x{n} grid, d w_m / d q",
        baseline=True,
    )
    _row(
        rows,
        "grad2-grid",
        "jax.grad planar2_indices w_m",
        n * n,
        "postures",
        _time_jax(special, (ax, ax, b), cfg.repeat),
        f"{n}x{n} grid, d w_m / d q",
    )

    arm3 = jaxime.PlanarArm.create([0.4, 0.35, 0.25], [1.5, 1.0, 0.5], dtype=cfg.dtype)
    a = [[1, 0, 0, 1, 0, 1], [0, 1, 0, 1, 1, 1], [0, 0, 1, 0, 1, 1]]
    act3 = jaxime.Actuation.create(np.array(a, float), np.array([1.0, 1.0, 0.8, 0.6, 0.6, 0.4]), dtype=cfg.dtype)
    n3 = cfg.sizes["grad3"]
    ax3 = _axes(n3, cfg.dtype)

    def g3(a1, a2, a3, im):
        return jax.grad(lambda q: jnp.sum(jaxime.extended_ime(arm3, act3, q, inv_mass=im).w_m))(_grid(a1, a2, a3))

    _row(
        rows,
        "grad3-grid",
        "jax.grad extended_ime w_m",
        n3**3,
        "postures",
        _time_jax(g3, (ax3, ax3, ax3, b), cfg.repeat),
        f"{n3}^3 grid, 3 links, 6 actuators",
        baseline=True,
    )


def mjx(rows, cfg, jnp, jax, jaxime):
    from jaxime.sim import mjx_arm
    from jaxime.sim import simulate_load_forces as simulate

    arm, act = jaxime.PlanarArm.paper_simulation(dtype=cfg.dtype), jaxime.Actuation.biarticular(dtype=cfg.dtype)
    sim = mjx_arm(arm, act, load_mass=0.5)
    bsz = cfg.sizes["mjx"]
    rng = np.random.default_rng(0)
    q = jnp.asarray(rng.uniform(-3, 3, (bsz, 2)), cfg.dtype)
    qd = jnp.asarray(rng.normal(size=(bsz, 2)), cfg.dtype)
    ctrl = jnp.asarray(rng.uniform(-2 / 3, 2 / 3, (bsz, 3)), cfg.dtype)

    def run(q, qd, ctrl):
        return simulate(sim, q, qd, ctrl).force

    t = _time_jax(run, (q, qd, ctrl), cfg.repeat)
    _row(
        rows,
        "mjx-verify",
        "simulate_load_forces (mjx.forward)",
        bsz,
        "commands",
        t,
        "load on the end point, one mjx.forward per command",
        baseline=True,
    )


def optimize(rows, cfg, jnp, jax, jaxime):
    from jaxime.optim import optimize_posture as opt

    arm = jaxime.PlanarArm.create([0.4, 0.35, 0.25], [1.5, 1.0, 0.5], dtype=cfg.dtype)
    a = [[1, 0, 0, 1, 0, 1], [0, 1, 0, 1, 1, 1], [0, 0, 1, 0, 1, 1]]
    act = jaxime.Actuation.create(np.array(a, float), np.array([1.0, 1.0, 0.8, 0.6, 0.6, 0.4]), dtype=cfg.dtype)
    nt = cfg.sizes["targets"]
    rng = np.random.default_rng(0)
    r = rng.uniform(0.3, 0.9, nt)
    th = rng.uniform(-math.pi, math.pi, nt)
    targets = jnp.asarray(np.stack([r * np.cos(th), r * np.sin(th)], -1), cfg.dtype)

    def solve():
        return jax.block_until_ready(opt(arm, act, "w_m", target=targets, inv_mass=2.0).q)

    t0 = time.perf_counter()
    solve()
    first = time.perf_counter() - t0
    t = _time_numpy(solve, max(1, cfg.repeat // 2))
    t.update(compile_s=first - t["best_s"], first_run_s=first, peak_bytes=None)
    _row(
        rows,
        "optimize",
        "optimize_posture (3 links, w_m)",
        nt,
        "targets",
        t,
        "8 restarts x 300 Adam steps per target, end point fixed",
        baseline=True,
    )


def sweep(rows, cfg, jnp, jax, jaxime):
    arm, act = jaxime.PlanarArm.paper_simulation(dtype=cfg.dtype), jaxime.Actuation.biarticular(dtype=cfg.dtype)
    total = int(float(cfg.sizes["sweep"]))
    km = 8
    n = max(2, int(round(math.sqrt(total / km))))
    ax = _axes(n, cfg.dtype)
    masses = jnp.linspace(0, 4, km, dtype=cfg.dtype)
    chunk = cfg.sizes.get("chunk", 1 << 18 if cfg.device == "cpu" else 1 << 24)

    def fn(q):
        r = jaxime.planar2_indices(arm, act, q[:, :2], q[:, 2])
        return {"w_m": r.w_m, "w_r": r.w_r}

    def run():
        return jax.block_until_ready(jaxime.sweep(fn, (ax, ax, masses), chunk=chunk))

    t0 = time.perf_counter()
    out = run()
    first = time.perf_counter() - t0
    t = _time_numpy(run, max(1, min(3, cfg.repeat // 2)))
    t.update(compile_s=max(first - t["best_s"], 0.0), first_run_s=first, peak_bytes=None)
    w = out["w_m"]
    note = (
        f"{n}x{n}x{km} (q1, q2, inv_mass), chunk {chunk} x {len(jax.devices())} device(s); "
        f"max w_m {float(w.max):.4f} at {np.asarray(w.argmax_point).round(3).tolist()}"
    )
    _row(rows, "sweep", "jaxime.sweep planar2 (min/max/mean/argmax)", n * n * km, "postures", t, note, baseline=True)


# --------------------------------------------------------------------------- driver


def add_arguments(parser):
    parser.add_argument("--device", choices=("cpu", "gpu"), default="cpu", help="backend to measure (default cpu)")
    parser.add_argument(
        "--dtype", choices=("float32", "float64"), default="float32", help="floating-point type (default float32)"
    )
    parser.add_argument("--quick", action="store_true", help="tiny sizes: a smoke test in seconds")
    parser.add_argument(
        "--sizes", default="", metavar="KEY=N,...", help="override sizes: " + ", ".join(DEFAULT_SIZES["cpu"])
    )
    parser.add_argument(
        "--only", default="", metavar="NAME,...", help="run only these workloads: " + ", ".join(WORKLOADS)
    )
    parser.add_argument("--repeat", type=int, default=5, help="timed runs per measurement (best is reported)")
    parser.add_argument("--json", metavar="PATH", help="write the rows and the machine's description as JSON")


def _parse_sizes(text, base):
    sizes = dict(base)
    for item in filter(None, (s.strip() for s in text.split(","))):
        key, _, val = item.partition("=")
        if key not in base and key != "chunk":
            raise ValueError(f"--sizes: unknown key {key!r}; expected one of {', '.join(base)}, chunk")
        sizes[key] = float(val) if key == "sweep" else int(float(val))
    return sizes


def _machine(jax):
    dev = jax.devices()[0]
    return dict(
        platform=dev.platform,
        device_kind=getattr(dev, "device_kind", ""),
        device_count=len(jax.devices()),
        cpu_count=os.cpu_count(),
        processor=platform.processor() or platform.machine(),
        python=sys.version.split()[0],
        jax=jax.__version__,
        numpy=np.__version__,
    )


def run(args):
    import jax

    jax.config.update("jax_platforms", "cuda" if args.device == "gpu" else "cpu")
    import jax.numpy as jnp  # float64 (x64) is switched on by the command line's entry, from --dtype

    import jaxime

    base = DEFAULT_SIZES["quick" if args.quick else args.device]
    cfg = argparse.Namespace(
        device=args.device,
        dtype=jnp.float64 if args.dtype == "float64" else jnp.float32,
        np_dtype=np.float64 if args.dtype == "float64" else np.float32,
        sizes=_parse_sizes(args.sizes, base),
        repeat=max(1, args.repeat),
    )
    only = [w for w in args.only.split(",") if w] or list(WORKLOADS)
    bad = [w for w in only if w not in WORKLOADS]
    if bad:
        raise ValueError(f"--only: unknown workload(s) {bad}; expected some of {', '.join(WORKLOADS)}")
    machine = _machine(jax)
    print(
        f"jaxime benchmark on {machine['device_count']} x {machine['platform']} {machine['device_kind']} "
        f"({machine['cpu_count']} CPU cores), jax {machine['jax']}, {args.dtype}"
    )
    print(
        f"  {'workload':<14} {'implementation':<36} {'count':>12} {'per second':>11} {'compile':>8} {'first':>8} "
        f"{'peak MiB':>10}  note"
    )
    rows = []
    t_start = time.perf_counter()
    for name in only:
        first = len(rows)
        try:
            globals()[name](rows, cfg, jnp, jax, jaxime)
            for r in rows[first:]:
                r["group"] = name  # the --only name each row belongs to
        except Exception as e:  # one workload that fails (memory, a missing peer) must not lose the others
            print(
                f"  {name:<14} failed: {type(e).__name__}: {str(e).splitlines()[0][:300] if str(e) else ''}", flush=True
            )
            rows.append(
                dict(
                    workload=name,
                    group=name,
                    impl="failed",
                    error=f"{type(e).__name__}: {e}"[:2000],
                    baseline=False,
                    rate=None,
                    extrapolated=False,
                )
            )
        if args.json:  # after every workload, so a run cut short keeps what it measured
            _ratios(rows)
            _write_json(args.json, machine, args.dtype, cfg.sizes, rows)
    _ratios(rows)
    _print_summary(rows)
    print(f"total {time.perf_counter() - t_start:.1f} s")
    if args.json:
        _write_json(args.json, machine, args.dtype, cfg.sizes, rows)
    return 0


def _write_json(path, machine, dtype, sizes, rows):
    with open(path, "w") as f:
        json.dump(dict(machine=machine, dtype=dtype, sizes=sizes, rows=rows), f, indent=1)


def _ratios(rows):
    base = {}
    for r in rows:
        if r["baseline"] and r["rate"]:
            base.setdefault(r["workload"], r["rate"])
    for r in rows:
        b = base.get(r["workload"])
        r["vs_baseline"] = None if b is None or r["rate"] is None else r["rate"] / b


def _print_summary(rows):
    print()
    print(f"  {'workload':<14} {'implementation':<36} {'per second':>11} {'x baseline':>10}")
    for r in rows:
        if r["rate"] is None:
            print(f"  {r['workload']:<14} failed: {r['error'][:100]}")
            continue
        ratio = "" if r["vs_baseline"] is None else f"{r['vs_baseline']:10.1f}"
        star = " (extrapolated from a sample)" if r["extrapolated"] else ""
        print(f"  {r['workload']:<14} {r['impl']:<36} {r['rate']:>11.3e} {ratio:>10}{star}")
