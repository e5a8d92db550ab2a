"""Fitting a model family with :func:`hystctl.identify.fit`'s keywords: its registered fitter.

Every family names its fitter in its registry line (:data:`hystctl.models.catalog.MODELS`,
``fit="module:function"``); :func:`fit_family` imports it and passes it the common keywords
its signature names (the others do not apply to the family) and the family's own
``options``. A fitter that also fits over several recordings names that function as its
``recordings`` attribute; :func:`fit_several` calls it (or, for the PI kinds,
:func:`~hystctl.identify.recordings.fit_recordings`). A family whose fitter reads a common
keyword differently (Preisach's levels are its operators) registers a small adaptor beside
its fitter.
"""

from __future__ import annotations

import inspect
from typing import Any

from hystctl.errors import InputError
from hystctl.models.catalog import MODELS
from hystctl.registry import import_target

__all__ = ["fit_family", "fit_several", "has_fitter", "several_kinds", "family_options",
           "COMMON_KEYWORDS", "SEVERAL_OPTIONS"]

#: the keywords of :func:`hystctl.identify.fit` every fitter may name
COMMON_KEYWORDS = frozenset({
    "thresholds", "n_operators", "method", "constraint", "dt", "seed", "n_starts", "max_iter",
    "input", "output", "direction", "warmup", "initial_state"})
#: the own options of the PI kinds' fit over several recordings
#: (:func:`~hystctl.identify.recordings.fit_recordings`)
SEVERAL_OPTIONS = {"pi": (), "mpim": (), "rdpi": ("rate_ridge",)}


def has_fitter(kind: str) -> bool:
    """Whether ``kind`` is a family with a registered fitter."""
    return kind in MODELS and MODELS.fitter_target(kind) is not None


def _fitter(kind: str):
    target = MODELS.fitter_target(kind) if kind in MODELS else None
    if target is None:
        raise InputError(f"kind: {kind!r} has no registered fitter")
    return import_target(target, what=f"fitter of {kind}")


def family_options(kind: str) -> list[str]:
    """The family's own options (its fitter's keywords beyond :data:`COMMON_KEYWORDS`), for
    a front end to offer and check (``compare --set KIND.OPTION=VALUE``)."""
    fitter = _fitter(kind)
    names: list[str] = []
    # an adaptor names the fitter it passes the options on to (``options_from``)
    for fn in (fitter, getattr(fitter, "options_from", None)):
        if fn is not None:
            names += [k for k, p in inspect.signature(fn).parameters.items()
                      if p.kind is inspect.Parameter.KEYWORD_ONLY
                      and k not in COMMON_KEYWORDS and k not in names]
    return names


def fit_family(kind: str, u, y, *, rate_tau=0.0, free_first=False, initial_state="zero",
               options: dict[str, Any] | None = None, **common):
    """Fit a family kind with :func:`hystctl.identify.fit`'s keywords (module docstring).

    ``warmup`` samples are run through the model but neither fitted nor scored;
    ``initial_state`` is ``"zero"``, ``"input"`` (the family's own conventions, e.g. the
    Preisach demagnetized states) or the model's state as an array; the families do not
    estimate it (``"estimate"``: refused).

    Raises
    ------
    InputError
        An option the family does not take (named), or one given twice.
    """
    if isinstance(initial_state, str) and initial_state not in ("zero", "input"):
        raise InputError(f"initial_state: the {kind} family starts from 'zero' or 'input' (or a "
                         f"given state), it does not estimate it ({initial_state!r}); use a "
                         "warm-up instead")
    if rate_tau not in (0, 0.0, None):
        raise InputError(f"rate_tau: the {kind} family takes no rate filter")
    if free_first:
        raise InputError(f"free_first: the {kind} family has no free thresholds")
    fitter = _fitter(kind)
    named = {k for k, p in inspect.signature(fitter).parameters.items()
             if p.kind is not inspect.Parameter.VAR_KEYWORD}
    kw: dict[str, Any] = {k: v for k, v in {**common, "initial_state": initial_state}.items()
                          if k in named}
    opts = dict(options or {})
    clash = sorted(set(opts) & set(kw))
    if clash:
        raise InputError(f"options: {clash[0]!r} is a keyword of fit(), not a family option")
    return fitter(u, y, **kw, **opts)


def several_kinds() -> list[str]:
    """The kinds fitted over several recordings (:func:`fit_several`), in catalog order."""
    from hystctl.identify.recordings import KINDS

    return [k for k in MODELS.kinds("fit")
            if k in KINDS or (has_fitter(k) and hasattr(_fitter(k), "recordings"))]


def fit_several(kind: str, recordings, *, options: dict[str, Any] | None = None,
                rate_tau=0.0, **common):
    """One ``kind`` model over several recordings, each from its own history.

    The PI kinds (``pi``, ``mpim``, ``rdpi``) by
    :func:`~hystctl.identify.recordings.fit_recordings`; a family by its fitter's
    ``recordings`` function (:mod:`hystctl.identify.multirec`), given the common keywords
    its signature names (``thresholds``, ``n_operators``, ``constraint``, ``input``,
    ``output``, ``direction``, ...) and the family's own options (in ``options``, or as
    further keywords; the PI kinds': :data:`SEVERAL_OPTIONS`, e.g. ``rdpi``'s
    ``rate_ridge``). The recordings carry their own warm-ups, initial states and sample
    times.

    Raises
    ------
    InputError
        A kind that is not fitted over several recordings (the valid ones named), an option
        the family does not take, one given twice.
    """
    from hystctl.identify.recordings import KINDS, fit_recordings

    if kind in KINDS:
        bad = sorted(set(options or {}) - set(SEVERAL_OPTIONS[kind]))
        if bad:
            valid = SEVERAL_OPTIONS[kind]
            raise InputError(f"options: the {kind} fit over several recordings takes no "
                             f"option {bad[0]!r}"
                             + (f" (valid: {', '.join(valid)})" if valid else ""))
        return fit_recordings(kind, recordings, rate_tau=rate_tau, **common, **(options or {}))
    several = getattr(_fitter(kind), "recordings", None) if has_fitter(kind) else None
    if several is None:
        raise InputError(f"kind: several recordings are fitted for {', '.join(several_kinds())}"
                         f"; the {kind} family is fitted from one recording at a time")
    if rate_tau not in (0, 0.0, None):
        raise InputError(f"rate_tau: the {kind} family takes no rate filter")
    own = {k for k in ("dt", "warmup", "initial_state") if common.get(k) is not None}
    if own:
        raise InputError(f"{sorted(own)[0]}: over several recordings each recording carries "
                         "its own sample time, warm-up and initial state (Recording)")
    named = {k for k, p in inspect.signature(several).parameters.items()
             if p.kind is inspect.Parameter.KEYWORD_ONLY}
    kw = {k: v for k, v in common.items() if k in named and k in COMMON_KEYWORDS}
    opts = {**{k: v for k, v in common.items() if k not in COMMON_KEYWORDS},
            **dict(options or {})}
    clash = sorted(set(opts) & set(kw))
    if clash:
        raise InputError(f"options: {clash[0]!r} is a keyword of fit(), not a family option")
    return several(recordings, **kw, **opts)
