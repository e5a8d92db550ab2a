"""Figures of the hysteresis families: a comparison's loop overlay and a Preisach Everett map.

Both draw into the caller's axes (``axes=``) or a figure of their own and return a
:class:`~hystctl.report.figure.Drawn` with the plotted arrays by name; neither saves nor shows
(the caller saves, :func:`hystctl.report.figure.save`).
"""

from __future__ import annotations

import numpy as np

from hystctl.report.figure import Drawn, new_axes, panel, thin

__all__ = ["compare_figure", "everett_figure"]


def compare_figure(comparison, *, axes=None, unit_u: str = "", unit_y: str = "") -> Drawn:
    """(a) The held-out loops, measured and every family's prediction; (b) the errors.

    Parameters
    ----------
    comparison : hystctl.identify.compare.Comparison
    axes : sequence of two Axes, optional
    unit_u, unit_y : str
        Axis units of the input and output.

    Returns
    -------
    Drawn
        ``data`` holds ``"measured"`` (x = input, y = output) and, per family, the loop
        ``"<kind>"`` and the error ``"<kind> error"`` (x = time in s, y = y - y_hat).
    """
    fig, (ax_loop, ax_err) = new_axes(axes, 2, layout=[["a", "b"]], figsize=(10.0, 4.3))
    d = Drawn(fig, [ax_loop, ax_err], info={"held_out": comparison.held_out,
                                            "best": comparison.best.kind})
    u, y, t = comparison.u_scored, comparison.y_scored, comparison.t_scored
    uu, yy = thin(u, y)
    d.line("measured", ax_loop, uu, yy, color="0.6", lw=2.6, label="measured", zorder=1)
    for c in comparison.candidates:
        if c.status != "ok":
            continue
        label = f"{c.kind} ({c.held['rms_pct']:.3g} %)"
        uu, yh = thin(u, c.y_hat)
        d.line(c.kind, ax_loop, uu, yh, lw=0.9, label=label)
        tt, ee = thin(t, y - c.y_hat)
        d.line(f"{c.kind} error", ax_err, tt, ee, lw=0.8, label=c.kind)
    ax_loop.set_xlabel(f"input [{unit_u}]" if unit_u else "input")
    ax_loop.set_ylabel(f"output [{unit_y}]" if unit_y else "output")
    ax_err.set_xlabel("time [s]" if comparison.t_unit == "s" else "sample")
    ax_err.set_ylabel(f"y - y_hat [{unit_y}]" if unit_y else "y - y_hat")
    panel(ax_loop, "a", "held-out loops (held-out rms)")
    panel(ax_err, "b", f"prediction error; best: {comparison.best.kind}")
    ax_loop.legend(loc="upper left", fontsize="small", frameon=False)
    return d


def everett_figure(model, *, axes=None) -> Drawn:
    """The Everett function ``E(alpha, beta)`` of a Preisach model on its grid (a heat map).

    Parameters
    ----------
    model : hystctl.models.PreisachModel
    axes : Axes, optional

    Returns
    -------
    Drawn
        ``data["everett"]`` holds ``x`` (beta levels), ``y`` (alpha levels) and ``E``.
    """
    fig, (ax,) = new_axes(axes, 1, figsize=(5.2, 4.4))
    alpha, beta, E = model.everett()
    h = model.step
    mesh = ax.pcolormesh(np.append(beta - h / 2, beta[-1] + h / 2),
                         np.append(alpha - h / 2, alpha[-1] + h / 2),
                         np.ma.masked_invalid(E), shading="flat")
    fig.colorbar(mesh, ax=ax, label=f"E [{model.output.unit}]" if model.output.unit else "E")
    unit = f" [{model.input.unit}]" if model.input.unit else ""
    ax.set_xlabel(f"beta (switch-down level){unit}")
    ax.set_ylabel(f"alpha (switch-up level){unit}")
    ax.set_aspect("equal")
    panel(ax, "a", "Everett function of the Preisach model")
    d = Drawn(fig, [ax], artists={"everett": mesh},
              data={"everett": {"x": beta, "y": alpha, "E": E}})
    return d
