"""The published numbers of the DEA paper, typed in once.

Source: "High-precision tracking control of a soft dielectric elastomer actuator
with inverse viscoelastic hysteresis compensation", IEEE/ASME Trans. Mechatronics (2018;
corresponding author G. Gu), DOI 10.1109/TMECH.2018.2873620
(project copy: ``papers/dea-tracking-control-mpim-dihc-pi.txt`` of the shared notes).

Everything here is a constant copied from the paper; nothing is computed from our runs. The
report puts these beside our numbers.

* :data:`TABLE_I` -- identified MPIM (normalized displacement -> normalized voltage, eq. 4).
* :data:`TABLE_II` -- e_rms and e_m (eqs. 6, 7) in % for "Without", "DIHC", "DIHC+PI" at
  0.1..1.0 Hz. Our controller kinds are ``none``, ``feedforward`` (DIHC) and ``combined``
  (DIHC + PI, eq. 8).
* :data:`TEXT` -- numbers quoted in the text (Figs. 4, 10, 12, 14, the abstract).
"""

from __future__ import annotations

import pandas as pd

__all__ = [
    "CITATION",
    "CONTROLLER_LABELS",
    "TABLE_I",
    "TABLE_II",
    "TEXT",
    "PI_GAINS",
    "FIGURE_HZ",
    "table_i",
    "table_ii",
]

CITATION = (
    "High-precision tracking control of a soft dielectric elastomer "
    "actuator with inverse viscoelastic hysteresis compensation, IEEE/ASME Trans. "
    "Mechatronics, 2018 (corresponding author G. Gu), DOI 10.1109/TMECH.2018.2873620"
)

#: our controller kind -> the paper's column name in Table II / legend text
CONTROLLER_LABELS: dict[str, str] = {
    "none": "Without",
    "feedforward": "DIHC",
    "combined": "DIHC+PI",
    "pi": "PI only",
}

#: PI feedback of eq. (8): ``PI = kp + ki / s``
PI_GAINS: dict[str, float] = {"kp": 0.4, "ki": 4.0}

#: the reference (or staircase) frequencies the paper's figures show, in Hz: Fig. 5A-C and
#: Fig. 10 at 0.1 Hz, Fig. 12 at 0.1 Hz (A-C) and 1 Hz (D-F)
FIGURE_HZ: dict[str, tuple[float, ...]] = {
    "fig5": (0.1,),
    "fig10": (0.1,),
    "fig12": (0.1, 1.0),
}

#: Table I: thresholds r_i, weights a_i and the polynomial g_1..g_3 (normalized units).
TABLE_I: dict[str, tuple[float, ...]] = {
    "r": (0.0, 0.1, 0.2, 0.4, 0.9),
    "a": (-0.7243, -0.1067, -0.1150, -0.0415, -0.0435),
    "g": (-0.2657, 2.1901, 0.0012),
}

#: Table II: frequency [Hz] -> {controller kind: (e_rms %, e_m %)}.
TABLE_II: dict[float, dict[str, tuple[float, float]]] = {
    0.1: {"none": (27.04, 38.14), "feedforward": (1.73, 4.75), "combined": (0.19, 1.24)},
    0.2: {"none": (27.38, 38.50), "feedforward": (1.53, 4.34), "combined": (0.37, 1.36)},
    0.3: {"none": (27.63, 38.79), "feedforward": (1.59, 4.41), "combined": (0.74, 1.81)},
    0.4: {"none": (27.19, 38.71), "feedforward": (1.85, 4.95), "combined": (1.16, 2.53)},
    0.5: {"none": (27.52, 39.25), "feedforward": (1.98, 5.07), "combined": (1.38, 3.02)},
    0.6: {"none": (27.33, 39.56), "feedforward": (1.94, 5.03), "combined": (1.33, 2.98)},
    0.7: {"none": (27.55, 39.79), "feedforward": (1.98, 5.06), "combined": (1.64, 3.65)},
    0.8: {"none": (28.38, 40.40), "feedforward": (1.86, 4.71), "combined": (1.86, 3.86)},
    0.9: {"none": (27.36, 40.47), "feedforward": (1.95, 4.85), "combined": (1.80, 3.95)},
    1.0: {"none": (27.52, 40.63), "feedforward": (2.93, 6.61), "combined": (0.92, 2.48)},
}

#: Numbers quoted in the text (errors in %, frequencies in Hz).
TEXT: dict[str, float] = {
    # Sec. II-B, Fig. 4 (sweep 0.01-10 Hz): negative displacement above the "critical
    # frequency" of 1 Hz, two resonances, and the Remark's natural frequency of about 3 Hz
    "fig4_critical_hz": 1.0,
    "fig4_resonance_1_hz": 1.5,
    "fig4_resonance_2_hz": 3.0,
    "fig4_natural_hz": 3.0,
    # Sec. III-B, Fig. 10 (0.1 Hz): DIHC alone, and without any controller
    "fig10_dihc_e_rms": 1.73,
    "fig10_dihc_e_m": 4.75,
    "fig10_without_e_rms": 27.04,
    "fig10_without_e_m": 38.14,
    # Sec. IV, Fig. 12: DIHC+PI at 0.1 Hz and the reduction against DIHC alone
    "fig12_0.1hz_combined_e_rms": 0.19,
    "fig12_0.1hz_combined_e_m": 1.24,
    "fig12_0.1hz_reduction_e_rms": 89.01,
    "fig12_0.1hz_reduction_e_m": 73.89,
    # Fig. 12 at 1 Hz: from DIHC to DIHC+PI
    "fig12_1hz_dihc_e_rms": 2.93,
    "fig12_1hz_combined_e_rms": 0.92,
    "fig12_1hz_dihc_e_m": 6.61,
    "fig12_1hz_combined_e_m": 2.48,
    # Fig. 14: PI feedback alone, "the maximum tracking error is more than 12 %" (a bound)
    "fig14_pi_only_e_m_min": 12.0,
    # Abstract: worst case over 0.1..1 Hz, without -> DIHC+PI
    "abstract_e_m_without": 40.63,
    "abstract_e_m_combined": 3.95,
    "abstract_e_rms_without": 28.38,
    "abstract_e_rms_combined": 1.86,
}


def table_i() -> pd.DataFrame:
    """Table I as a frame: one row per operator ``i`` with ``r_i``, ``a_i`` and ``g_i``.

    Returns
    -------
    DataFrame
        Columns ``i, r, a, g`` (``g`` is NaN for i = 4, 5); normalized units.
    """
    n = len(TABLE_I["r"])
    g = list(TABLE_I["g"]) + [float("nan")] * (n - len(TABLE_I["g"]))
    return pd.DataFrame(
        {"i": range(1, n + 1), "r": TABLE_I["r"], "a": TABLE_I["a"], "g": g}
    )


def table_ii() -> pd.DataFrame:
    """Table II in long form: one row per (controller, frequency).

    Returns
    -------
    DataFrame
        Columns ``controller`` (our kind), ``frequency_hz``, ``e_rms_pct``, ``e_m_pct``;
        ordered none, feedforward, combined, then by frequency.
    """
    rows = [
        {"controller": kind, "frequency_hz": f, "e_rms_pct": v[0], "e_m_pct": v[1]}
        for kind in ("none", "feedforward", "combined")
        for f, by_kind in TABLE_II.items()
        for v in [by_kind[kind]]
    ]
    return pd.DataFrame(rows)
