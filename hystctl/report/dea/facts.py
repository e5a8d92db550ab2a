"""The numbers the DEA section's text states, computed from its run folders and tables.

The index (:mod:`hystctl.report.dea.index`) only formats; every number it prints comes from
a function here (our side) or from :mod:`hystctl.report.dea.paper` (the paper's side). Each
function returns ``None`` (or an empty result) when the runs it needs are absent, and the text
then leaves the statement out rather than guess.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd

from hystctl.report.rundata import Experiment, RunSet

__all__ = ["NEGATIVE_FRACTION", "twin_params", "first_spec", "pi_gains", "baseline_map",
           "error_range", "noise_floor", "scored_cycles", "SteadyFacts", "steady_facts",
           "identification_region", "crossing_frequency",
           "SweepFacts", "sweep_facts", "largest_drop", "is_increasing", "run_count",
           "pi_units_rows"]

#: "negative displacement" in the sweep: below this fraction of the displacement range (1 %,
#: six times the twin's sensor noise, so noise alone never counts)
NEGATIVE_FRACTION = 0.01


def _first_meta(e: Experiment | None, controller: str | None = None) -> dict:
    if e is None:
        return {}
    run = e.first_run(controller)
    return {} if run is None else e.meta(run)


def twin_params(runs: RunSet) -> dict:
    """The plant section of the first tracking run's meta.json (the twin's resolved values)."""
    for name in ("tracking", "pi_only", "creep", "staircase", "sweep"):
        m = _first_meta(runs.experiment(name))
        plant = m.get("plant") or (m.get("spec") or {}).get("plant")
        if isinstance(plant, dict) and plant:
            return plant
    return {}


def first_spec(runs: RunSet, experiment: str, controller: str | None = None) -> dict:
    """The resolved spec of the first run of ``experiment`` (of one controller label)."""
    return _first_meta(runs.experiment(experiment), controller).get("spec") or {}


def pi_gains(runs: RunSet) -> tuple[float, float] | None:
    """``(kp, ki [1/s])`` of the tracking experiment's combined (DIHC + PI) controller."""
    ctrl = first_spec(runs, "tracking", "combined").get("controller") or {}
    try:
        return float(ctrl["kp"]), float(ctrl["ki"])
    except (KeyError, TypeError, ValueError):
        return None


def baseline_map(runs: RunSet, experiment: str) -> tuple[str, str] | None:
    """``(map name, its description)`` of the ``none`` controller of ``experiment``."""
    ctrl = first_spec(runs, experiment, "none").get("controller") or {}
    if not isinstance(ctrl, dict) or ctrl.get("kind") != "none":
        return None
    name = str(ctrl.get("map", "normalized"))
    try:
        from hystctl.controllers import OPEN_LOOP_MAPS

        return name, OPEN_LOOP_MAPS.get(name, "")
    except ImportError:
        return name, ""


def error_range(summary: pd.DataFrame, column: str = "e_rms_pct",
                controller: str | None = None) -> tuple[float, float] | None:
    """``(min, max)`` of one error column [%] over the rows (of one controller label)."""
    s = summary if controller is None else summary[summary["controller"].astype(str)
                                                   == controller]
    v = s[column].to_numpy(dtype=float)
    v = v[np.isfinite(v)]
    return (float(v.min()), float(v.max())) if v.size else None


def noise_floor(runs: RunSet) -> float | None:
    """e_rms [%] that the sensor noise alone gives: ``noise_std / (r_n range) * 100``.

    The twin's noise is ``noise_std`` of its displacement range; e_rms divides by the
    reference's range, ``max r_n - min r_n`` of that range (from a tracking run's data).
    """
    sigma = twin_params(runs).get("noise_std")
    tr = runs.experiment("tracking")
    d = tr.run_data("combined") if tr is not None else None
    if sigma is None or d is None or "r_n" not in d:
        return None
    span = float(np.ptp(d["r_n"].to_numpy(dtype=float)))
    return 100.0 * float(sigma) / span if span > 0 else None


@dataclass(frozen=True)
class SteadyFacts:
    """How a tracking experiment's runs were scored (from summary.csv and meta.json)."""

    runs: int
    steady: int
    scored_cycles: int | None
    duration_s: float | None
    preroll: dict | None
    settled_s: float | None
    samples_min: int | None
    samples_max: int | None


def steady_facts(e: Experiment) -> SteadyFacts | None:
    """Scored cycles, the steady-state verdicts and the pre-roll of an experiment's runs.

    ``settled_s`` is the latest settling time over the runs (``settled_cycle / f``, s after
    the recorded start); ``samples_*`` the range of N (the scored samples).
    """
    s = e.summary
    if s.empty or "steady" not in s.columns:
        return None
    steady = s["steady"].astype(str).str.lower().eq("true")
    spec = e.meta(str(s.iloc[0]["run"])).get("spec", {})
    width = (s["window_end_s"] - s["window_start_s"]) * s["frequency_hz"]
    k = np.unique(np.round(width.to_numpy(dtype=float)).astype(int))
    settled = (s["settled_cycle"].astype(float) / s["frequency_hz"].astype(float)).to_numpy()
    n = s["n_scored"].to_numpy(dtype=float) if "n_scored" in s else np.array([np.nan])
    return SteadyFacts(
        runs=int(len(s)), steady=int(steady.sum()),
        scored_cycles=int(k[0]) if k.size == 1 else None,
        duration_s=spec.get("duration"), preroll=spec.get("preroll"),
        settled_s=float(np.nanmax(settled)) if np.isfinite(settled).any() else None,
        samples_min=int(np.nanmin(n)) if np.isfinite(n).any() else None,
        samples_max=int(np.nanmax(n)) if np.isfinite(n).any() else None,
    )


def identification_region(runs: RunSet) -> dict | None:
    """The fit's ``region`` block (fit.json): the stable region the model was fitted on."""
    ident = runs.identification("identify")
    if ident is None:
        return None
    region = ident.fit.get("region")
    return region if isinstance(region, dict) else None


def scored_cycles(e: Experiment) -> tuple[int, int] | None:
    """``(scored cycles, cycles per run)`` of a tracking experiment (the same for every run).

    From the summary's ``window_start_s``/``window_end_s`` and the runs' ``cycles``; ``None``
    when either is not recorded or the runs differ.
    """
    s = e.summary
    if not {"window_start_s", "window_end_s", "frequency_hz"} <= set(s.columns) or s.empty:
        return None
    width = (s["window_end_s"] - s["window_start_s"]) * s["frequency_hz"]
    scored = np.unique(np.round(width.to_numpy(dtype=float)).astype(int))
    total = e.meta(str(s.iloc[0]["run"])).get("spec", {}).get("cycles")
    if scored.size != 1 or not isinstance(total, int):
        return None
    return int(scored[0]), total


def crossing_frequency(summary: pd.DataFrame, column: str, bound: float) -> float | None:
    """The lowest frequency [Hz] from which on ``column`` exceeds ``bound`` at every frequency.

    ``None`` when the highest frequency does not exceed it.
    """
    s = summary.sort_values("frequency_hz")
    f = s["frequency_hz"].to_numpy(dtype=float)
    above = s[column].to_numpy(dtype=float) > bound
    if not above.size or not above[-1]:
        return None
    k = above.size - 1
    while k > 0 and above[k - 1]:
        k -= 1
    return float(f[k])


@dataclass(frozen=True)
class SweepFacts:
    """What the sweep run shows (Fig. 4), from its data.

    Attributes
    ----------
    peak_hz : float
        Instantaneous frequency [Hz] of the cycle with the largest peak-to-peak displacement.
    peak_ptp_mm : float
        That peak-to-peak displacement [mm].
    low_ptp_mm : float
        Peak-to-peak displacement of the first cycle (quasi-static) [mm].
    negative_hz : float or None
        Instantaneous frequency [Hz] where the displacement first falls below
        ``-NEGATIVE_FRACTION`` of the displacement range (``None``: never).
    negative_mm : float
        That threshold [mm].
    low_min_mm : float
        Lowest displacement of the first cycle (quasi-static) [mm].
    """

    peak_hz: float
    peak_ptp_mm: float
    low_ptp_mm: float
    negative_hz: float | None
    negative_mm: float
    low_min_mm: float = float("nan")


def sweep_facts(data: pd.DataFrame, f0: float, f1: float, duration: float,
                y_range: float | None = None) -> SweepFacts:
    """Resonance and negative displacement of a logarithmic sweep run.

    Parameters
    ----------
    data : DataFrame
        ``t`` [s], ``y`` [mm] of the sweep run.
    f0, f1 : float
        Start and end frequency [Hz] of ``f(t) = f0 (f1/f0)^(t/T)``.
    duration : float
        ``T`` [s].
    y_range : float, optional
        The displacement range [mm] for the negative threshold (default: ``ptp(y)``).
    """
    t = data["t"].to_numpy(dtype=float)
    y = data["y"].to_numpy(dtype=float)
    ratio = np.log(f1 / f0)
    f = f0 * np.exp((t - t[0]) / duration * ratio)
    # the sweep's phase in cycles, integral of f: one instantaneous cycle per unit
    phase = f0 * duration / ratio * (np.exp((t - t[0]) / duration * ratio) - 1.0)
    k = np.floor(phase).astype(np.int64)
    whole = k < int(np.floor(phase[-1]))
    g = pd.DataFrame({"k": k[whole], "y": y[whole], "f": f[whole]}).groupby("k")
    ptp = g["y"].max() - g["y"].min()
    fc = g["f"].mean()
    i = ptp.idxmax()
    thr = NEGATIVE_FRACTION * (float(y_range) if y_range else float(np.ptp(y)))
    neg = np.flatnonzero(y < -thr)
    return SweepFacts(float(fc[i]), float(ptp[i]), float(ptp.iloc[0]),
                      float(f[neg[0]]) if neg.size else None, thr,
                      float(g["y"].min().iloc[0]))


def largest_drop(f: np.ndarray, v: np.ndarray) -> tuple[int, float] | None:
    """Index ``i`` and size of the largest fall ``v[i] - v[i + 1]`` (``None``: never falls)."""
    d = np.asarray(v[:-1], dtype=float) - np.asarray(v[1:], dtype=float)
    if not d.size or d.max() <= 0:
        return None
    i = int(np.argmax(d))
    return i, float(d[i])


def is_increasing(v) -> bool:
    """Whether ``v`` rises at every step."""
    v = np.asarray(v, dtype=float)
    return bool(v.size > 1 and np.all(np.diff(v) > 0))


def run_count(runs: RunSet, names) -> int:
    """Runs in the summaries of the tracking experiments ``names`` (absent ones count 0)."""
    return sum(len(e.summary) for n in names if (e := runs.experiment(n)) is not None)


def pi_units_rows(runs: RunSet, kp_paper: float) -> pd.DataFrame | None:
    """PI alone under each reading of the PI's units (experiment ``pi_units``).

    Returns
    -------
    DataFrame or None
        ``factor`` (the run's kp over ``kp_paper``), ``kp``, ``ki`` [1/s], ``frequency_hz``,
        ``e_rms_pct``, ``e_m_pct``, ``steady``; ordered by factor.
    """
    e = runs.experiment("pi_units")
    if e is None or e.summary.empty:
        return None
    rows = []
    for _, r in e.summary.iterrows():
        ctrl = (e.meta(str(r["run"])).get("spec") or {}).get("controller") or {}
        try:
            kp, ki = float(ctrl["kp"]), float(ctrl["ki"])
        except (KeyError, TypeError, ValueError):
            continue
        rows.append({"factor": kp / kp_paper, "kp": kp, "ki": ki,
                     "frequency_hz": float(r["frequency_hz"]),
                     "e_rms_pct": float(r["e_rms_pct"]), "e_m_pct": float(r["e_m_pct"]),
                     "steady": str(r.get("steady", "")).strip().lower() == "true"})
    return pd.DataFrame(rows).sort_values("factor").reset_index(drop=True) if rows else None
