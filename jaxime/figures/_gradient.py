"""The gradient of ``w_m`` with respect to posture over a grid (``jax.grad``), for a 3-link arm."""

import jax
import jax.numpy as jnp
import numpy as np

from ..core.internal import pytree_dataclass
from ..planar import PAPER_INV_MASS, animal_actuation, extended_ime, three_link_arm
from . import _files as files
from . import _grids as grids
from . import _plot as plot
from ._batch import padded_map


def _w_m_3(q23, q1, arm, actuation, inv_mass):
    q = jnp.concatenate([jnp.reshape(q1, (1,)).astype(q23.dtype), q23])
    return extended_ime(arm, actuation, q, inv_mass=inv_mass).w_m


_w_m_and_grad = jax.jit(jax.vmap(jax.value_and_grad(_w_m_3), in_axes=(0, None, None, None, None)))


def _values(arm, actuation, q1, inv_mass, q23):
    return _w_m_and_grad(q23, q1, arm, actuation, inv_mass)


@pytree_dataclass
class GradientData:
    """``w_m`` and its gradient over a ``(q2, q3)`` grid (numpy).

    Attributes:
      q2, q3: ``(n,)`` cell centres [rad].
      w_m: ``(n, n)`` [N], ``[row = q3, col = q2]``.
      grad: ``(n, n, 2)``, ``d w_m / d(q2, q3)`` [N/rad].
      w_m_step: ``(n, n)``, ``w_m`` after a step of ``step`` rad along the gradient.
      w_m_q1: ``(n, n)``, ``w_m`` with the shoulder turned by 1.3 rad.
    """

    q2: np.ndarray
    q3: np.ndarray
    w_m: np.ndarray
    grad: np.ndarray
    w_m_step: np.ndarray
    w_m_q1: np.ndarray


def gradient_data(arm=None, actuation=None, inv_mass=PAPER_INV_MASS, n=96, q1=0.0, step=1e-3):
    """``w_m`` and ``jax.grad`` of it over ``(q2, q3)`` in ``[-pi, pi]^2`` for a 3-link arm.

    Args:
      arm: a 3-link arm (default :func:`~jaxime.planar.three_link_arm`: links 0.5, 0.4, 0.3 m,
        thin rods of 1 kg/m).
      actuation: default :func:`~jaxime.planar.animal_actuation`.
      inv_mass: ``1 / Mp`` [1/kg].
      n: grid cells per axis (even).
      q1: the fixed shoulder angle [rad].
      step: the step [rad] of the uphill check.

    Returns:
      A :class:`GradientData`.
    """
    arm = three_link_arm() if arm is None else arm
    actuation = animal_actuation() if actuation is None else actuation
    t = grids.cell_centres(-np.pi, np.pi, n)
    dtype = arm.lengths.dtype
    q23 = np.stack(np.meshgrid(t, t, indexing="xy"), -1).reshape(-1, 2).astype(dtype)
    q1, im = jnp.asarray(q1, dtype), jnp.asarray(inv_mass, dtype)
    w, g = padded_map(_values, [q23], (arm, actuation, q1, im))
    unit = g / np.maximum(np.linalg.norm(g, axis=-1, keepdims=True), np.finfo(dtype).tiny)
    # The same compiled function evaluates the step and the shifted shoulder angle.
    w_step, _ = padded_map(_values, [(q23 + step * unit).astype(dtype)], (arm, actuation, q1, im))
    w_q1, _ = padded_map(_values, [q23], (arm, actuation, q1 + 1.3, im))

    def r(a, *s):
        return np.asarray(a, float).reshape((n, n) + s)

    return GradientData(t, t, r(w), r(g, 2), r(w_step), r(w_q1))


def gradient_figure(path, arm=None, actuation=None, inv_mass=PAPER_INV_MASS, n=96, arrows=16):
    """The gradient of ``w_m`` with respect to posture, as arrows over the ``w_m`` map.

    Returns:
      The fraction of grid points where a small step along the gradient raises ``w_m``, and the
      largest change of ``w_m`` when ``q1`` changes (relative to its maximum).
    """
    import matplotlib.colors as mcolors

    note = (
        grids.arm_text(arm) if arm is not None else "Arm: links 0.5, 0.4, 0.3 m (thin rods, 1 kg/m), horizontal plane"
    )
    acts = ("actuators: one mono-articular per joint, bi-articular on joints 1-2 and 2-3, one tri-articular, each 0.5 N m"
            if actuation is None else f"{actuation.n_actuators} actuators")  # fmt: skip
    d = gradient_data(arm, actuation, inv_mass, n)
    w, g = d.w_m, d.grad
    gn = np.linalg.norm(g, axis=-1)
    moving = gn > 0
    out = {
        "uphill_fraction": float(np.mean(d.w_m_step[moving] > w[moving])),
        "q1_spread_rel": float(np.max(np.abs(d.w_m_q1 - w)) / np.max(w)),
        "w_m_max_N": float(np.max(w)),
        "grad_finite_fraction": float(np.mean(np.isfinite(g))),
    }
    png, npz = grids.npz_path(path)
    extent = (-np.pi, np.pi, -np.pi, np.pi)
    k = max(1, n // arrows)
    sl = (slice(k // 2, None, k), slice(k // 2, None, k))
    t = d.q2
    u = g / np.where(gn > 0, gn, 1)[..., None]
    with plot.style():
        fig = plot.figure(12, 6.4)
        axes = fig.subplots(1, 2, sharex=True, sharey=True)
        im = plot.heatmap(axes[0], w, extent)
        fig.colorbar(im, ax=axes[0], shrink=0.85, label=r"$w_m$ [N]")
        X, Y = np.meshgrid(t, t, indexing="xy")
        axes[0].quiver(X[sl], Y[sl], u[..., 0][sl], u[..., 1][sl], color="white", edgecolor="black", linewidth=0.6,
                       angles="xy", scale_units="xy", scale=1 / (0.75 * k * (t[1] - t[0])), width=0.005)  # fmt: skip
        axes[0].set_title(r"$w_m$ and the direction of $\nabla_q w_m$ (arrows, unit length)")
        pos = gn[gn > 0]
        im = plot.heatmap(axes[1], np.where(gn > 0, gn, np.nan), extent, cmap="magma",
                          norm=mcolors.LogNorm(vmin=max(np.percentile(pos, 1), 1e-6 * pos.max()), vmax=pos.max()))  # fmt: skip
        fig.colorbar(im, ax=axes[1], shrink=0.85, label=r"$|\nabla_q w_m|$ [N/rad]")
        axes[1].set_title(r"size of the gradient $|\nabla_q w_m|$")
        for ax in axes:
            plot.pi_ticks(ax.xaxis)
            plot.pi_ticks(ax.yaxis)
            ax.set_xlabel(r"$q_2$ [rad]")
        axes[0].set_ylabel(r"$q_3$ [rad]")
        fig.suptitle(
            r"Gradient of $w_m$ with respect to posture (jax.grad over the grid), 3-link arm with 6 actuators",
            fontweight="bold",
        )
        grids.caption(
            fig,
            f"{note}, at rest, load {1 / inv_mass:g} kg; {acts}. Redundant arm: minimum-norm joint acceleration. q1 = 0: "
            "the indices do not depend on q1 (largest change when q1 moves "
            f"1.3 rad: {out['q1_spread_rel']:.1e} of the maximum). A step of 1e-3 rad along the arrow raises w_m at "
            f"{100 * out['uphill_fraction']:.1f}% of the {moving.sum()} grid points. Right: the gradient's size (log scale); "
            "it is largest along thin lines of steep change, such as the flanks of the narrow ridges of high w_m.",
            width=140,
        )
        files.save_arrays(
            npz, inv_mass=inv_mass, q2=d.q2, q3=d.q3, w_m=d.w_m, grad=d.grad, w_m_step=d.w_m_step, w_m_q1=d.w_m_q1
        )
        files.save_figure(fig, png)
    return out
