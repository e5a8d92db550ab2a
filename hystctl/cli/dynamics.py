"""``hystctl identify --dynamics``: a Hammerstein fit beside the static one.

The static model is fitted as without the option; then the same hysteresis kind, thresholds,
warm-up and initial state with linear dynamics after it
(:func:`hystctl.identify.hammerstein.fit_hammerstein`). The model file written is the
Hammerstein model; the printed table has both models' rows (identification and every held-out
part), the static ones marked ``static:``, so the two are compared on the same held-out
samples; the model file's ``fit.static`` block keeps the static errors.

A Hammerstein model that fits its own identification data worse than the static model is
refused (exit code 2, both models' numbers in the message) and nothing is written: a model
file is read by feedforward controllers and reports that would not see a warning flag, and
the static model the user needs instead is one option away (``--dynamics auto`` returns it
by itself when no order helps).
"""

from __future__ import annotations

from hystctl.errors import InputError

__all__ = ["hammerstein_rows", "dynamics_tables"]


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


def hammerstein_rows(text: str, *, kind: str, static, rows: list, block: dict, u, y, u_all,
                     y_all, cut, vdf, vdt, v_warm, dt, thresholds, operators, warmup: int,
                     initial_state: str, method: str, signals: tuple, direction: str, where):
    """Fit the Hammerstein model; return ``(result, rows, block)`` for the output and file.

    ``rows`` are the static fit's table rows (``(label, n, errors, where)``); the returned
    rows are the Hammerstein ones, then the static ones labelled ``static: ...``. With
    ``text == "auto"`` the order is chosen first
    (:func:`hystctl.identify.hammerstein.select_dynamics`: on the validation recording when
    there is one, else on the last part of the identification data); its rows come last,
    labelled ``auto: ORDER``; when no dynamics predict better, the static model is returned
    (and written) with the selection in its ``fit`` block.

    Raises
    ------
    InputError
        No sample time, a method other than ``lsq``, an estimated initial state, a bad order.
    DataError
        An order the data do not support (from the fit), or a Hammerstein model that fits its
        own identification data worse than the static model (never written).
    """
    from hystctl.identify import predict
    from hystctl.identify.hammerstein import (
        check_not_worse,
        fit_hammerstein,
        order_text,
        parse_dynamics,
        select_dynamics,
    )

    if dt is None:
        raise InputError("--dynamics: the dynamics need the sample time; give --time COLUMN "
                         "or --sample-rate HZ")
    if method != "lsq":
        raise InputError(f"--dynamics: the Hammerstein fit fixes the thresholds (--method lsq), "
                         f"got --method {method}")
    if initial_state not in ("zero", "input"):
        raise InputError("--dynamics: the Hammerstein fit starts from the zero state or relaxed "
                         "at the first input; use --initial-state zero or input")
    thr = thresholds if thresholds is not None else static.model_.thresholds
    selection = None
    try:
        order = parse_dynamics(text)
        if order == ("auto",):
            val = None if vdf is None else (vdf["u"].to_numpy(), vdf["y"].to_numpy(), v_warm)
            selection = select_dynamics(kind, u, y, dt=dt, thresholds=thr, warmup=warmup,
                                        initial_state=initial_state, validate=val)
            order = selection.chosen
        res = None if order is None else fit_hammerstein(
            kind, u, y, order, dt=dt, thresholds=thr, warmup=warmup, input=signals[0],
            output=signals[1], direction=direction, initial_state=initial_state)
    except InputError as exc:
        msg = exc.message
        raise InputError(msg if msg.startswith("--dynamics") else f"--dynamics: {msg}") from None
    sel_rows = []
    if selection is not None:
        where_sel = "validation" if vdf is not None else "tail"
        sel_rows = [(f"auto: {r['order']}" + (" (chosen)" if r["order"] ==
                                              order_text(selection.chosen) else ""),
                     r["n"], {"rms_pct": r["heldout_rms_pct"], "max_pct": r["heldout_max_pct"],
                              "rms": r["heldout_rms"], "max_abs": r["heldout_max_abs"]},
                     where_sel) for r in selection.rows if r["status"] == "ok"]
    if res is None:  # auto chose no dynamics: the static model is the answer
        block = {**block, "dynamics_selection": selection.to_dict()}
        return static, rows + sel_rows, block
    check_not_worse(res, float(static.rms_pct), float(static.max_pct))
    label = order_text(order)
    out_rows = [("identification", res.n_samples, res, rows[0][3])]
    new = {**res.to_dict(), "dynamics": label, "data": block.get("data"),
           "static": {"kind": kind, "rms_pct": float(static.rms_pct),
                      "max_pct": float(static.max_pct)}}
    if selection is not None:
        new["dynamics_selection"] = selection.to_dict()
    if cut is not None:
        held = predict(res.model_, u_all, y_all, dt=dt, warmup=cut, initial_state=res.state_)
        h = {**{k: float(v) for k, v in held.errors.items()}, "n": int(len(u_all) - cut)}
        new["split"] = {**block["split"], **h}
        new["static"]["split"] = block["split"]
        out_rows.append(("held out (split)", h["n"], h, where(cut, len(u_all) - 1)))
    if vdf is not None:
        vp = predict(res.model_, vdf["u"].to_numpy(), vdf["y"].to_numpy(), dt=vdt,
                     warmup=v_warm, initial_state=initial_state)
        h = {**{k: float(v) for k, v in vp.errors.items()}, "n": int(vp.n_scored)}
        new["validation"] = {**block["validation"], **h}
        if selection is not None:
            new["validation"]["chose_the_order"] = True
        new["static"]["validation"] = block["validation"]
        chose = " (chose the order)" if selection is not None else ""
        out_rows.append((rows[-1][0] + chose, h["n"], h, rows[-1][3]))
    out_rows += [(f"static: {label}", n, e, w) for label, n, e, w in rows]
    return res, out_rows + sel_rows, new
