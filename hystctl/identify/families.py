"""The fitters of the hysteresis families beyond PI/MPIM/RDPI, looked up by model kind.

:func:`hystctl.identify.fit` hands these kinds to :func:`fit_family`, which translates the
common keywords and passes the family's own ``options``:

============  ================================================  ==============================
kind          fitter                                            options
============  ================================================  ==============================
``gpi``       :func:`hystctl.identify.gpi.fit_gpi`              ``degree``
``preisach``  :func:`hystctl.identify.preisach.fit_preisach`    ``n_levels`` (= n_operators),
                                                                ``input_range``,
                                                                ``smoothness``, ``transition``
``bouc_wen``  :func:`hystctl.identify.bouc_wen.fit_bouc_wen`    ``n``, ``substeps``, ``form``
``bouc_wen_oscillator``  :func:`~hystctl.identify.bouc_wen_oscillator.fit_bouc_wen_oscillator`
              ``form``, ``substeps``, ``interpolation``, ``output_filter``, ``beta``, ``m``,
              ``fix_nu``, ``short``, ``start`` (output error; needs ``dt``)
============  ================================================  ==============================

Each fitter lives in its own module, imported when its kind is first fitted.
"""

from __future__ import annotations

from typing import Any

from hystctl.errors import InputError
from hystctl.registry import import_target

__all__ = ["FITTERS", "fit_family"]

#: kind -> "module:function" of its fitter
FITTERS: dict[str, str] = {
    "gpi": "hystctl.identify.gpi:fit_gpi",
    "preisach": "hystctl.identify.preisach:fit_preisach",
    "bouc_wen": "hystctl.identify.bouc_wen:fit_bouc_wen",
    "bouc_wen_oscillator": "hystctl.identify.bouc_wen_oscillator:fit_bouc_wen_oscillator",
}


def fit_family(kind: str, u, y, *, thresholds=None, n_operators=None, method="lsq",
               constraint="none", dt=None, seed=0, n_starts=None, max_iter=1000, input=None,
               output=None, direction=None, rate_tau=0.0, free_first=False, warmup=0,
               initial_state="zero", options: dict[str, Any] | None = None):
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
        raise InputError(f"rate_tau: the {kind} family is rate independent; it takes no rate "
                         "filter")
    if free_first:
        raise InputError(f"free_first: the {kind} family has no free thresholds")
    opts = dict(options or {})
    kw: dict[str, Any] = dict(method=method, input=input, output=output, direction=direction,
                              warmup=warmup, initial_state=initial_state)
    if kind == "preisach":
        if n_operators is not None:
            if "n_levels" in opts and opts["n_levels"] != n_operators:
                raise InputError(f"n_levels: {opts['n_levels']} disagrees with n_operators "
                                 f"{n_operators} (for preisach they are the same); give one")
            opts.setdefault("n_levels", n_operators)
        kw.update(thresholds=thresholds, constraint="nonneg" if constraint == "none" else
                  constraint)
    elif kind == "gpi":
        kw.update(thresholds=thresholds, n_operators=n_operators, constraint=constraint)
    elif kind == "bouc_wen":
        kw.update(thresholds=thresholds, n_operators=n_operators, constraint=constraint,
                  n_starts=n_starts, max_iter=max_iter, seed=seed, dt=dt)
    elif kind == "bouc_wen_oscillator":
        kw.update(thresholds=thresholds, n_operators=n_operators, constraint=constraint,
                  n_starts=n_starts, max_iter=None if max_iter == 1000 else max_iter,
                  seed=seed, dt=dt)
    else:
        raise InputError(f"kind: {kind!r} is not a family of {', '.join(FITTERS)}")
    clash = sorted(set(opts) & set(kw))
    if clash:
        raise InputError(f"options: {clash[0]!r} is a keyword of fit(), not a family option")
    fitter = import_target(FITTERS[kind], what=f"fitter of {kind}")
    return fitter(u, y, **kw, **opts)
