"""Figure of an identified model against its recordings: the loops and the error over time.

One column per recording (the identification data first, then every held-out one), drawn
from the model file and the recordings themselves:

row 1
    the measured output against the input (grey) and the model's (colour); a Hammerstein
    model also shows its static part alone (dashed), the hysteresis before the dynamics;
row 2
    the error ``y - y_hat`` against time (or sample number), with the warm-up that was run but
    not scored shaded;
row 3 (two-input CRPI models only)
    each block against time: ``H1[u]``, ``H2[F]`` and the coupling ``lambda(u, F)`` (piezo
    eq. 9), so a reader sees what each part carries.

The model runs from the papers' zero state over every sample (or the state and warm-up the
record names); the errors in the titles are those of
:func:`hystctl.identify.prediction.predict` (% of the measured output's peak-to-peak range over
the scored samples), the numbers ``identify`` prints.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hystctl.report.colors import color_of
from hystctl.report.figure import Drawn, new_axes, panel, thin

__all__ = ["FitRecord", "fit_figure"]


@dataclass
class FitRecord:
    """One recording to draw a model against.

    Attributes
    ----------
    label : str
        ``"identification"``, ``"held out (FILE)"``, ...
    u : ndarray, shape (n,) or (n, 2)
        Input in the model's input units (two columns, ``u`` and ``F``, for a two-input model).
    y : ndarray, shape (n,)
        Measured output in the model's output units.
    t : ndarray, shape (n,), optional
        Sample times in s (else the sample number is the axis).
    dt : float, optional
        Sample time in s (rate-dependent models).
    warmup : int
        Leading samples run but not scored.
    initial_state : str or ndarray
        As :func:`hystctl.identify.prediction.predict`.
    """

    label: str
    u: np.ndarray
    y: np.ndarray
    t: np.ndarray | None = None
    dt: float | None = None
    warmup: int = 0
    initial_state: object = "zero"


def _predict(model, rec: FitRecord):
    from hystctl.identify.prediction import predict

    u = np.asarray(rec.u, dtype=float)
    y = np.asarray(rec.y, dtype=float)
    if u.ndim == 2:  # two inputs: no warm-up estimate, the zero state (as identify's crpi)
        y_hat, _ = model.predict(u, dt=rec.dt)
        from hystctl.identify.result import errors

        return y_hat, errors(y[rec.warmup:], y_hat[rec.warmup:])
    p = predict(model, u, y, dt=rec.dt, warmup=rec.warmup, initial_state=rec.initial_state)
    return p.y_hat, p.errors


def fit_figure(model, records, *, source: str = "", axes=None) -> Drawn:
    """The model against each recording (module docstring).

    Parameters
    ----------
    model : HysteresisModel
    records : sequence of FitRecord
    source : str
        The model file, for the footer.
    axes : sequence of Axes, optional
        ``rows x len(records)`` axes, row by row.

    Returns
    -------
    Drawn
        ``data["<label> measured"]``, ``data["<label> model"]`` (x = input, y = output),
        ``data["<label> error"]`` (x = time, y = y - y_hat); a Hammerstein model adds
        ``"<label> static"``, a CRPI ``"<label> H1"``, ``"<label> H2"``, ``"<label> lambda"``;
        ``info["errors"]`` the errors per record.
    """
    records = list(records)
    if not records:
        raise ValueError("fit_figure: no recording to draw")
    two = getattr(model, "n_inputs", 1) == 2 and getattr(model, "kind", "") == "crpi"
    rows = 3 if two else 2
    cols = len(records)
    letters = "abcdefghijklmnopqrstuvwxyz"
    layout = [[letters[r * cols + c] for c in range(cols)] for r in range(rows)]
    fig, axs = new_axes(axes, rows * cols, layout=layout,
                        figsize=(max(5.5, 4.8 * cols), 3.3 * rows + 0.6),
                        margins=(0.85, 0.25, 0.75, 0.45, 0.85, 0.95))
    d = Drawn(fig, list(axs), info={"errors": {}})
    unit_u = getattr(model.input, "unit", "") if hasattr(model, "input") else ""
    unit_y = model.output.unit
    name_u = getattr(model.input, "name", "") if hasattr(model, "input") else ""
    name_u = name_u or "input"
    name_y = model.output.name or "output"
    from matplotlib.ticker import FormatStrFormatter
    color = color_of(model.kind)
    for c, rec in enumerate(records):
        ax_l, ax_e = axs[c], axs[cols + c]
        y = np.asarray(rec.y, dtype=float)
        u = np.asarray(rec.u, dtype=float)
        u1 = u[:, 0] if u.ndim == 2 else u
        t = np.arange(y.size, dtype=float) if rec.t is None else np.asarray(rec.t, dtype=float)
        y_hat, err = _predict(model, rec)
        d.info["errors"][rec.label] = err
        uu, yy, yh = thin(u1, y, y_hat)
        d.line(f"{rec.label} measured", ax_l, uu, yy, color="0.6", lw=2.2, label="measured")
        d.line(f"{rec.label} model", ax_l, uu, yh, color=color, lw=0.9, label=model.kind)
        if model.kind == "hammerstein" and getattr(model, "static", None) is not None:
            ys, _ = model.static.predict(u1, dt=rec.dt)
            uu, yss = thin(u1, ys)
            d.line(f"{rec.label} static", ax_l, uu, yss, color=color, lw=0.8, ls="--",
                   label=f"static part ({model.static.kind})")
        ax_l.set_xlabel(f"{name_u} [{unit_u}]" if unit_u else name_u)
        ax_l.set_ylabel(f"{name_y} [{unit_y}]" if unit_y else name_y)
        ax_l.legend(loc="upper left", fontsize="small", frameon=False)
        title = rec.label
        if err:
            title += f": rms {err['rms_pct']:.3g} %, max {err['max_pct']:.3g} %"
        panel(ax_l, layout[0][c], title)
        tt, ee = thin(t, y - y_hat)
        d.line(f"{rec.label} error", ax_e, tt, ee, color=color, lw=0.7)
        if rec.warmup:
            ax_e.axvspan(t[0], t[min(rec.warmup, t.size - 1)], color="0.88", zorder=0,
                         label="warm-up (not scored)")
            ax_e.legend(loc="upper right", fontsize="small", frameon=False)
        ax_e.axhline(0.0, color="0.5", lw=0.6)
        ax_e.set_xlabel("t [s]" if rec.t is not None else "sample")
        ax_e.set_ylabel(f"measured - model [{unit_y}]" if unit_y else "measured - model")
        ax_e.yaxis.set_major_formatter(FormatStrFormatter("%.3g"))
        panel(ax_e, layout[1][c], "model error")
        if two:
            ax_b = axs[2 * cols + c]
            parts = (("H1", model.h1.predict(u[:, 0], dt=rec.dt)[0]),
                     ("H2", model.h2.predict(u[:, 1], dt=rec.dt)[0]))
            if model.coupling is not None:
                parts += (("lambda", model.coupling.predict(u)[0]),)
            for k, (name, v) in enumerate(parts):
                tt, vv = thin(t, v)
                d.line(f"{rec.label} {name}", ax_b, tt, vv, color=f"C{k}", lw=0.9,
                       label={"H1": "H1[u] (eq. 6)", "H2": "H2[F] (eq. 7)",
                              "lambda": "lambda(u, F) (eq. 8)"}[name])
            ax_b.set_xlabel("t [s]" if rec.t is not None else "sample")
            ax_b.set_ylabel(f"block output [{unit_y}]" if unit_y else "block output")
            ax_b.legend(loc="upper right", fontsize="small", frameon=False)
            panel(ax_b, layout[2][c], "the CRPI's blocks (eq. 9)")
    fig.text(0.005, 0.004, f"model {model.kind} · file {source}" if source else
             f"model {model.kind}", fontsize=7, color="0.35", ha="left", va="bottom")
    return d
