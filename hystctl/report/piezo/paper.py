"""The piezo paper's published numbers (``papers/piezo-cross-coupling-crpi.txt``), typed once.

Units are the paper's (printed um; see :mod:`hystctl.plants.piezo_twin` on why they are not
micrometres of the 19 um actuator).
"""

from __future__ import annotations

__all__ = ["TABLE2", "TABLE3", "COMPENSATION", "FIG4A", "TEXT", "STROKE_UM", "STIFFNESS"]

#: Table 2: thresholds r [V]; classical PI weights w; rate-dependent PI slopes k and offsets a
TABLE2 = {
    "r": (0.0, 5.0, 10.0, 15.0, 20.0, 25.0, 45.0),
    "w": (0.644080, 0.124298, 0.121281, 0.089255, 0.080102, -0.254660, 0.543367),
    "k": (-0.001260, 0.006158, 0.012658, 0.019138, 0.025697, 0.032294, 0.037195),
    "a": (0.001178, 3.218373, 6.441789, 9.661166, 12.88137, 16.10247, 19.32157),
}

#: Table 3: output errors (max, min, mean) of the RDPI (Case 1) and the CRPI (Case 2)
TABLE3 = {"rdpi": (0.5342, 0.000016, 0.3128), "crpi": (0.4959, 0.000006, 0.2363)}

#: Fig. 8 in the text: max and mean error with and without the compensator, the reduction
COMPENSATION = {"with": (0.5284, 0.1527), "without": (3.4861, 1.7485), "reduction_pct": 91.0}

#: Fig. 4a in the text: f [Hz] -> (loop length [V], maximum width)
FIG4A = {10.0: (50.0, 7.0), 100.0: (42.0, 9.0), 200.0: (30.0, 15.0)}

#: other numbers of the text
TEXT = {
    "fig5_mean_error_pi": 0.8173,
    "fig5_mean_error_rdpi": 0.3128,
    "fig7_mean_error": 0.3575,
    "fig7_min_error": 0.0069,
    "network_max_train_error_nm": 2.2,
    "network_min_train_error_nm": 0.5,
}

#: Table 1: open-loop stroke [um] and stiffness [N/um]
STROKE_UM = 19.0
STIFFNESS = 60.0
