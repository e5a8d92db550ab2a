"""The Hammerstein model's static kind and input delay, chosen on training data with its order.

``dynamics: auto`` chooses the linear order on held-out *training* samples
(:func:`hystctl.identify.hammerstein.select_dynamics`: the last part of one recording;
:func:`hystctl.identify.hammerstein_recordings.select_dynamics_recordings`: the last
recording, fitted on the others). The same criterion chooses two more things when asked
(``static: auto``, ``nk: auto``):

* the static kind among :data:`STATICS` (the classical PI, piezo eq. 5, or the modified PI
  with its cubic input polynomial, DEA eq. 4): a PI's loops are point-symmetric, and a
  stack whose gain falls along its stroke (the piezo twin's Preisach density, centred near
  0 V) leaves a PI 3.5 % of shape misfit that no dynamics can remove;
* the input delay ``nk`` in samples among :data:`DELAYS`: an amplifier's roll-off and a
  mechanical mode, driven far below their corners, act as a delay of a few samples (the
  piezo twin's 406 Hz amplifier and 760 Hz mode: 0.49 ms, about five samples at 10 kHz),
  which low orders with ``nk = 1`` can only mimic with pole-zero pairs that fit the training
  rates and not five times faster ones.

Every pair ``(static, nk)`` is run through the order selection; the pair and order with the
smallest held-out rms error win (ties by the maximum, then the simpler: PI before MPIM, the
smaller delay). No dynamics at all is a candidate of every static kind, so a choice of
``None`` means that no dynamics predicted better than the best static model. The held-out
data that rank the families are never used.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from hystctl.errors import HystctlError, InputError
from hystctl.identify.hammerstein import AUTO_ORDERS, order_text

__all__ = ["Choice", "choose", "STATICS", "DELAYS", "AUTO"]

#: static kinds tried by ``static: auto``
STATICS = ("pi", "mpim")
#: input delays tried by ``nk: auto`` (samples)
DELAYS = tuple(range(0, 9))
#: the word that asks for a choice
AUTO = "auto"


@dataclass
class Choice:
    """The static kind, delay and order chosen (``order`` None: no dynamics won).

    ``rows``: every ``(static, nk, order)`` tried with its held-out errors or the reason it
    was refused; ``criterion``: what the held-out samples were.
    """

    static: str
    nk: int
    order: tuple | None
    rows: list = field(default_factory=list)
    criterion: str = ""

    def sentence(self) -> str:
        """One line for the fit's notes."""
        tried = {(r["static"], r["nk"]) for r in self.rows}
        return (f"static {self.static}, delay {self.nk} sample(s) and "
                f"{order_text(self.order)} chosen among {len(tried)} static kind / delay "
                f"pair(s) by the {self.criterion}")


def _key(row: dict, static_rank: int, nk: int) -> tuple:
    return (row["heldout_rms_pct"], row["heldout_max_pct"], static_rank, nk)


def choose(select, static: str, nk, order, *, thresholds_for) -> Choice:
    """Choose the static kind and the delay where they are ``"auto"`` (module docstring).

    Parameters
    ----------
    select : callable
        ``select(static, thresholds, nk, orders) -> Selection``: the order selection on
        training data (one of the two ``select_dynamics`` functions, bound to the data).
    static : str
        A static kind, or ``"auto"`` (:data:`STATICS`).
    nk : int or str
        A delay in samples, or ``"auto"`` (:data:`DELAYS`).
    order : tuple
        ``("auto",)`` or one order (then only it and no dynamics compete).
    thresholds_for : callable
        ``thresholds_for(static)``: the operator thresholds of a static kind.

    Raises
    ------
    DataError
        No pair could be fitted at all (every reason listed).
    """
    statics = STATICS if static == AUTO else (static,)
    delays = DELAYS if nk == AUTO else (int(nk),)
    orders = AUTO_ORDERS if order == ("auto",) else (order,)
    rows, best, criterion, errors = [], None, "", []
    for rank, kind in enumerate(statics):
        thr = thresholds_for(kind)
        for d in delays:
            try:
                sel = select(kind, thr, d, orders)
            except HystctlError as exc:
                errors.append(f"{kind}, delay {d}: {exc.message}")
                continue
            criterion = sel.criterion
            for r in sel.rows:
                rows.append({"static": kind, "nk": d, **r})
                if r.get("status") != "ok":
                    continue
                dyn = None if r["order"] == "none" else _order_of(r["order"], orders)
                cand = (_key(r, rank, 0 if dyn is None else d), kind, d, dyn)
                if best is None or cand[0] < best[0]:
                    best = cand
    if best is None:
        from hystctl.errors import DataError

        raise DataError("hammerstein auto: nothing could be fitted: " + "; ".join(errors))
    _, kind, d, dyn = best
    return Choice(kind, d, dyn, rows, criterion)


def _order_of(text: str, orders) -> tuple:
    for o in orders:
        if order_text(o) == text:
            return o
    raise InputError(f"hammerstein auto: order {text!r} was not among those tried")


def check_choice(static, nk) -> None:
    """``static`` and ``nk`` are a kind or ``"auto"``, an integer delay >= 0 or ``"auto"``."""
    if static != AUTO and static not in ("pi", "mpim", "rdpi"):
        raise InputError(f"options: hammerstein.static: {static!r}; valid: pi, mpim, rdpi, "
                         "auto")
    if nk != AUTO and (isinstance(nk, bool) or not isinstance(nk, int | np.integer) or nk < 0):
        raise InputError(f"options: hammerstein.nk: the delay must be an integer >= 0 samples "
                         f"or auto, got {nk!r}")
