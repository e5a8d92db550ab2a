"""``hystctl identify --dynamics``: a Hammerstein fit beside the static one (issue 12).

The static model is fitted as without the option; then the same hysteresis kind, thresholds
and warm-up with linear dynamics after it (:func:`hystctl.identify.hammerstein.fit_hammerstein`).
The model file written is the Hammerstein model; the printed table has both models' rows
(identification and every held-out part), the static ones marked ``static:``, so the two are
compared on the same held-out samples; the model file's ``fit.static`` block keeps the static
errors.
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
    rows are the Hammerstein ones, then the static ones labelled ``static: ...``.

    Raises
    ------
    InputError
        No sample time, a method other than ``lsq``, an estimated initial state, a bad order.
    DataError
        An order the data do not support (from the fit).
    """
    from hystctl.identify import predict
    from hystctl.identify.hammerstein import fit_hammerstein

    if dt is None:
        raise InputError("--dynamics: the dynamics need the sample time; give --time COLUMN "
                         "or --sample-rate HZ")
    if method != "lsq":
        raise InputError(f"--dynamics: the Hammerstein fit fixes the thresholds (--method lsq), "
                         f"got --method {method}")
    if initial_state not in ("zero", "input"):
        raise InputError("--dynamics: the Hammerstein fit starts from the zero state; use "
                         "--initial-state zero or input")
    thr = thresholds if thresholds is not None else static.model_.thresholds
    try:
        res = fit_hammerstein(kind, u, y, text, dt=dt, thresholds=thr, warmup=warmup,
                              input=signals[0], output=signals[1], direction=direction)
    except InputError as exc:
        msg = exc.message
        raise InputError(msg if msg.startswith("--dynamics") else f"--dynamics: {msg}") from None
    out_rows = [("identification", res.n_samples, res, rows[0][3])]
    new = {**res.to_dict(), "dynamics": text, "data": block.get("data"),
           "static": {"kind": kind, "rms_pct": float(static.rms_pct),
                      "max_pct": float(static.max_pct)}}
    if cut is not None:
        held = predict(res.model_, u_all, y_all, dt=dt, warmup=cut, initial_state="zero")
        h = {**{k: float(v) for k, v in held.errors.items()}, "n": int(len(u_all) - cut)}
        new["split"] = {**block["split"], **h}
        new["static"]["split"] = block["split"]
        out_rows.append(("held out (split)", h["n"], h, where(cut, len(u_all) - 1)))
    if vdf is not None:
        vp = predict(res.model_, vdf["u"].to_numpy(), vdf["y"].to_numpy(), dt=vdt,
                     warmup=v_warm, initial_state="zero")
        h = {**{k: float(v) for k, v in vp.errors.items()}, "n": int(vp.n_scored)}
        new["validation"] = {**block["validation"], **h}
        new["static"]["validation"] = block["validation"]
        out_rows.append((rows[-1][0], h["n"], h, rows[-1][3]))
    out_rows += [(f"static: {label}", n, e, w) for label, n, e, w in rows]
    return res, out_rows, new
