"""The project's compiled step on test inputs: the reference the generated C is held to.

:func:`test_inputs` draws references and measurements that exercise the step's branches
(reversals at every scale, minor loops, jumps, the PI's saturation in both directions);
:func:`reference_commands` runs the project's compiled step on them
(:mod:`hystctl.codegen.reference_template`, the step the loops inline, then their
slew-and-clip); :func:`compare` says how far the generated C is from it.
"""

from __future__ import annotations

import numpy as np

from hystctl.codegen.plan import Plan

__all__ = ["test_inputs", "reference_commands", "compare"]


def _walk(rng, n: int, lo: float, hi: float) -> np.ndarray:
    # piecewise-linear segments of random lengths (1 to 200 samples) between random levels:
    # reversals small and large, slow and fast, nested minor loops; now and then a jump
    out = np.empty(n)
    k = 0
    x = rng.uniform(lo, hi)
    while k < n:
        length = int(rng.integers(1, 200))
        span = (hi - lo) * rng.choice([0.02, 0.1, 0.5, 1.0])
        target = float(np.clip(x + rng.uniform(-span, span), lo, hi))
        seg = np.linspace(x, target, length + 1)[1:]
        m = min(length, n - k)
        out[k:k + m] = seg[:m]
        k += m
        x = target
        if rng.random() < 0.05:
            x = rng.uniform(lo, hi)
    return out


def _reference_range(plan: Plan) -> tuple[float, float]:
    p = plan.params
    if plan.step == "two_level":
        return (p["y_zero"] + 0.02 * p["y_range"], p["y_zero"] + 0.98 * p["y_range"])
    top = abs(float(p["gain"])) * float(p["u_hi"])
    return (0.02 * top, 0.9 * top)


def test_inputs(plan: Plan, n: int, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """Random references ``(n, n_ref)`` and measurements ``(n, n_out)``, float32 values.

    The reference walks over the controller's range; the tracked output follows it with a
    random lag and offset (errors of both signs, large enough to saturate the command now and
    then); a load cell (``F_m``) reads a slow walk over the load's range. Every value is
    rounded to float32, so that it is exact in both generated precisions.
    """
    rng = np.random.default_rng([int(seed), 2025])
    lo, hi = _reference_range(plan)
    ref = np.column_stack([_walk(rng, n, lo, hi) for _ in range(plan.n_ref)])
    ys = np.empty((n, plan.n_out))
    span = hi - lo
    for i, name in enumerate(plan.outputs):
        if name == "F_m":
            f_lo, f_hi = (float(plan.params.get("f_lo", -50.0)),
                          float(plan.params.get("f_hi", 50.0)))
            ys[:, i] = _walk(rng, n, 0.5 * f_lo, 0.5 * f_hi)
        else:
            lag = np.concatenate([ref[:1, 0], ref[:-1, 0]])
            offset = _walk(rng, n, -0.3 * span, 0.3 * span)
            ys[:, i] = lag + offset + rng.normal(0.0, 0.002 * span, n)
    return (ref.astype(np.float32).astype(float), ys.astype(np.float32).astype(float))


def reference_commands(plan: Plan, ref, ys, state=None):
    """The project's compiled step on ``ref`` and ``ys`` from the initial (or given) state.

    Returns
    -------
    u : ndarray, shape (n, n_cmd)
        The commands after the loop's slew-and-clip (from ``plan.safe``).
    finite : ndarray of bool, shape (n,)
    state : ndarray
        The controller's final state (the project's layout).
    """
    from hystctl.codegen import reference_template
    from hystctl.loop.compiled import specialise

    mod = specialise(reference_template, controller_step=plan.compiled.step)
    cs = plan.initial_state() if state is None else np.asarray(state, dtype=float)
    return mod.run(np.ascontiguousarray(ref, dtype=float), np.ascontiguousarray(ys, dtype=float),
                   cs, plan.compiled.params, plan.lo.copy(), plan.hi.copy(), plan.slew.copy(),
                   plan.safe.copy(), plan.n_cmd)


def compare(u, u_ref, plan: Plan | None = None) -> dict[str, float]:
    """How far ``u`` is from ``u_ref``: ``max_abs`` (command units), ``max_fs`` (relative to
    each command's full scale ``hi - lo``, with ``plan``) and ``max_rel`` (to ``|u_ref|``,
    over the samples where ``|u_ref|`` is at least 1 % of the full scale)."""
    u = np.asarray(u, dtype=float)
    u_ref = np.asarray(u_ref, dtype=float)
    d = np.abs(u - u_ref)
    out = {"max_abs": float(d.max(initial=0.0))}
    if plan is not None:
        span = plan.hi - plan.lo
        out["max_fs"] = float((d / span).max(initial=0.0))
        big = np.abs(u_ref) >= 0.01 * span
        out["max_rel"] = float((d[big] / np.abs(u_ref[big])).max(initial=0.0))
    return out
