"""What the model commands print and draw: parameter tables, the fit table, the figures.

Rich tables of a model file's parameters (:func:`model_tables`: one row per operator, then the
scalars; a crpi model's parts, a Hammerstein model's dynamics), the table of fit errors per
scored part (:func:`fit_table`), and the figures beside a model file (:func:`fit_figures`).
"""

from __future__ import annotations

import math
from pathlib import Path

from hystctl.errors import InputError

__all__ = ["model_tables", "fit_table", "save_and_show", "fit_figures", "where",
           "sample_error", "dynamics_tables", "fmt", "scored_rows"]


def fmt(x: float) -> str:
    return f"{x:.6g}"


def model_tables(model) -> list:
    """Rich tables of a model's parameters."""
    return param_tables(model.to_dict())


def param_tables(d: dict) -> list:
    """One row per operator, then the scalars; an inverse model's forward model follows."""
    from rich.markup import escape
    from rich.table import Table

    if d.get("kind") == "crpi":
        # eq. 9: the voltage and load parts as tables, the network in one line
        out = [*param_tables({**d["h1"], "notes": "H1, voltage hysteresis (eq. 6)"}),
               *param_tables({**d["h2"], "notes": "H2, load hysteresis (eq. 7)"})]
        if d.get("coupling"):
            out.extend(param_tables(d["coupling"]))
        return out
    if d.get("kind") == "coupling":
        n = len(d["hidden"]["biases"])
        t = Table(show_header=False, box=None, title=escape(
            f"coupling network lambda(u, F) (eq. 8): 2 inputs, {n} logistic hidden units, "
            "linear output"), title_justify="left")
        t.add_row("output bias", fmt(float(d["output_layer"]["bias"])))
        return [t]

    inp, outp = d.get("input") or {}, d.get("output") or {}
    title = f"{d.get('kind', '?')} model ({d.get('direction', 'forward')}"
    def sig(x: dict) -> str:
        return f"{x.get('name', '?')} [{x['unit']}]" if x.get("unit") else x.get("name", "?")

    if inp or outp:
        title += f": {sig(inp)} -> {sig(outp)}"
    title = escape(title + ")")
    if d.get("kind") == "inverse":
        title = escape(f"inverse model ({d.get('method', '?')}) of:")
    tables: list = []
    per_op: list[str] = []
    thresholds = d.get("thresholds")
    if isinstance(thresholds, list):
        m = len(thresholds)
        per_op = [k for k, v in d.items() if isinstance(v, list) and len(v) == m and k != "poly"]
        t = Table(title=title, title_justify="left")
        t.add_column("i", justify="right")
        for k in per_op:
            t.add_column(k, justify="right")
        for i in range(m):
            t.add_row(str(i + 1), *(fmt(d[k][i]) for k in per_op))
        tables.append(t)
    s = Table(show_header=False, box=None, title=None if per_op else title, title_justify="left")
    for k, v in d.items():
        if k in per_op or k in ("kind", "direction", "input", "output", "notes", "fit", "model",
                                "method"):
            continue
        if k == "poly" and d.get("kind") == "mpim" and len(v) == 3:
            for name, x in zip(("g1", "g2", "g3"), v, strict=True):
                s.add_row(name, fmt(x))
        elif isinstance(v, float):
            s.add_row(k, fmt(v))
        elif isinstance(v, (str, int)):
            s.add_row(k, escape(str(v)))
        elif isinstance(v, list) and v and all(isinstance(x, list) for x in v):
            # a Preisach triangle: its size (the weights are in the model file)
            s.add_row(k, f"{len(v)} rows, {sum(len(x) for x in v)} values (see the file)")
        elif isinstance(v, list) and 0 < len(v) <= 10 and all(
                isinstance(x, int | float) for x in v):
            s.add_row(k, ", ".join(fmt(x) for x in v))
    if d.get("notes"):
        s.add_row("notes", escape(str(d["notes"])))
    tables.append(s)
    if isinstance(d.get("model"), dict):
        tables.extend(param_tables(d["model"]))
    if isinstance(d.get("static"), dict) and isinstance(d.get("dynamics"), dict):
        tables.extend(param_tables(d["static"]) + dynamics_tables(d))
    return tables


def save_and_show(con, result, out: Path, block: dict, rows: list) -> None:
    """Write the fitted model (with its fit record ``block``) to ``out``, then print its
    parameters and its error table."""
    from hystctl.files.modelfile import save_model

    try:
        save_model(result.model_, out, fit=block)
    except OSError as exc:
        raise InputError(f"--out: {out}: cannot write: {exc.strerror or exc}") from None
    for t in model_tables(result.model_):
        con.print(t)
    con.print(fit_table(result, rows))


def show_warnings(con, warnings) -> None:
    """Each of a fit's warnings on its own line, in the warning style (a held-out part where
    the simplest model predicts better, confounded regressors, ...)."""
    from rich.markup import escape

    for w in warnings:
        con.print(escape(f"warning: {w}"), style="bold yellow")


def fit_table(result, rows: list | None = None):
    """The fit errors: one row per scored part (identification, held-out parts)."""
    from rich.markup import escape
    from rich.table import Table

    unit = result.model_.output.unit
    t = Table(title="fit", title_justify="left")
    for name in ("data", "samples", "rms %", "max %", f"rms {unit}".strip(),
                 f"max {unit}".strip()):
        t.add_column(name, justify="left" if name == "data" else "right")
    if rows is None:
        rows = [("identification", result.n_samples, result, "")]
    for label, n, e, _ in rows:
        get = (lambda k, e=e: getattr(e, k)) if not isinstance(e, dict) else e.__getitem__
        t.add_row(escape(label), str(n), f"{get('rms_pct'):.4g}", f"{get('max_pct'):.4g}",
                  fmt(get("rms")), fmt(get("max_abs")))
    # a network's training (the coupling model) solves no linear system: no condition number
    cond = (f", condition number {result.cond:.3g}" if math.isfinite(result.cond)
            else ", no linear regressor (no condition number)")
    caption = (
        f"% of the measured output's peak-to-peak range over the scored samples; method "
        f"{result.method}{cond}, {result.seconds:.3g} s"
        + (f"; {result.notes}" if result.notes else "")
    )
    t.caption = escape(caption)
    t.caption_justify = "left"
    return t


def where(df, first: int, last: int) -> str:
    """``samples a..b (t = x..y s)`` of a table, for the scored-samples line."""
    text = f"samples {first}..{last}"
    if "t" in df:
        t = df["t"].to_numpy()
        text += f" (t = {t[first]:.10g}..{t[last]:.10g} s)"
    return text


def sample_error(exc, df, path: Path, option: dict[str, str]):
    """A too-large sample found by the fit, named by file, option, column and time."""
    from hystctl.errors import DataError

    key = "u" if exc.role == "input" else "y"
    i = exc.index
    when = f", t = {df['t'].to_numpy()[i]:g} s" if "t" in df else ""
    row = df.attrs.get("first_row", 0) + i
    tail = exc.message.split(" is ", 1)[1]
    return DataError(f"{path}: {option[key]} column {df.attrs['names'][key]!r}: sample {i} "
                     f"(data row {row}{when}) is {tail}")


def dynamics_tables(d: dict) -> list:
    """Rich table of a Hammerstein model file's ``dynamics`` (coefficients and poles)."""
    import numpy as np
    from rich.table import Table

    from hystctl.models.hammerstein import continuous_poles

    dyn = d["dynamics"]
    t = Table(title=f"dynamics ({dyn['kind']}, Ts = {dyn['dt']:g} s, unit static gain): "
                    "A(q^-1) y = B(q^-1) w", title_justify="left")
    t.add_column("i", justify="right")
    t.add_column("b_i", justify="right")
    t.add_column("a_i", justify="right")
    b, a = dyn["b"], dyn["a"]
    for i in range(max(len(b), len(a))):
        t.add_row(str(i), f"{b[i]:.6g}" if i < len(b) else "", f"{a[i]:.6g}" if i < len(a) else "")
    poles = continuous_poles(np.asarray(a), float(dyn["dt"]))
    if poles.size:
        t.caption = "poles (rad/s): " + ", ".join(
            f"{p.real:.4g}{p.imag:+.4g}j" if abs(p.imag) > 0 else f"{p.real:.4g}" for p in poles)
        t.caption_justify = "left"
    return [t]


def fit_figures(con, out: Path, recs) -> None:
    """``MODEL.png/.pdf`` beside the model file (:func:`hystctl.report.draw.draw_model`).

    ``recs``: ``(label, frame, warm-up samples, dt, initial state)`` per recording, the frames
    as read (columns ``u``, ``y``, optionally ``F`` and ``t``).
    """
    from hystctl.report.draw import draw_model
    from hystctl.report.fit_figures import FitRecord

    records = []
    for label, frame, warm, dt, init in recs:
        u = frame["u"].to_numpy()
        if "F" in frame:
            import numpy as np

            u = np.column_stack([u, frame["F"].to_numpy()])
        records.append(FitRecord(label, u, frame["y"].to_numpy(),
                                 frame["t"].to_numpy() if "t" in frame else None, dt=dt,
                                 warmup=int(warm), initial_state=init))
    drew = draw_model(out, records)
    con.print("figures: " + ", ".join(str(p) for p in drew.files))


def scored_rows(scored, frames) -> list:
    """The fit table's rows ``(label, n, errors, where)`` of a fit's scored parts.

    ``scored``: :class:`hystctl.identify.fitrecording.Scored` parts; ``frames[i]`` the table of
    recording ``i`` as read (the identification data first, then the held-out files), whose
    samples ``where`` names.
    """
    return [(s.label, s.n, s.errors,
             where(frames[s.recording], s.first, s.last) if s.recording is not None
             else s.where) for s in scored]
