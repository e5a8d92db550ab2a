"""The piezo paper's published numbers (``papers/piezo-cross-coupling-crpi.txt``), typed once.

Units are the paper's: um (of the device under test, the P-841.6 stack), V, N, s. Everything
the paper derives from these (its reductions) is computed here, not typed.
"""

from __future__ import annotations

__all__ = ["TABLE2", "TABLE3", "COMPENSATION", "FIG4A", "TEXT", "LOAD_ACTUATOR",
           "reductions"]

#: Table 2: thresholds r [V]; classical PI weights w; rate-dependent PI slopes k and offsets a
TABLE2 = {
    "r": (0.0, 5.0, 10.0, 15.0, 20.0, 25.0, 45.0),
    "w": (0.644080, 0.124298, 0.121281, 0.089255, 0.080102, -0.254660, 0.543367),
    "k": (-0.001260, 0.006158, 0.012658, 0.019138, 0.025697, 0.032294, 0.037195),
    "a": (0.001178, 3.218373, 6.441789, 9.661166, 12.88137, 16.10247, 19.32157),
}

#: Table 3: output errors (max, min, mean) of the RDPI (Case 1) and the CRPI (Case 2), um
TABLE3 = {"rdpi": (0.5342, 0.000016, 0.3128), "crpi": (0.4959, 0.000006, 0.2363)}

#: Fig. 8 in the text: (max, mean) error in um with and without the compensator; the text
#: rounds the reduction to "about 91%" (:func:`reductions` computes both from these)
COMPENSATION = {"with": (0.5284, 0.1527), "without": (3.4861, 1.7485),
                "reduction_text_pct": 91.0}

#: Fig. 4a in the text: f [Hz] -> (loop length [V], maximum width [um])
FIG4A = {10.0: (50.0, 7.0), 100.0: (42.0, 9.0), 200.0: (30.0, 15.0)}

#: other numbers of the text (um unless the key says otherwise)
TEXT = {
    "fig5_mean_error_pi": 0.8173,
    "fig5_mean_error_rdpi": 0.3128,
    "fig7_mean_error": 0.3575,
    "fig7_min_error": 0.0069,
    "network_max_train_error_nm": 2.2,
    "network_min_train_error_nm": 0.5,
    "identification_amplitude_v": 50.0,
    "identification_frequency_hz": 2.5,
}

#: Table 1: the *load* actuator PSt150/7/20 VS12 (not the device under test): open-loop
#: stroke [um] and stiffness [N/um]
LOAD_ACTUATOR = {"stroke_um": 19.0, "stiffness_n_per_um": 60.0}


def reductions() -> dict[str, float]:
    """The paper's Fig. 8 reductions, in %, from its printed errors.

    Returns
    -------
    dict
        ``mean_pct = 100 (1 - 0.1527 / 1.7485)`` (the "about 91%" of the text) and ``max_pct
        = 100 (1 - 0.5284 / 3.4861)``.
    """
    (w_max, w_mean), (o_max, o_mean) = COMPENSATION["with"], COMPENSATION["without"]
    return {"mean_pct": 100.0 * (1.0 - w_mean / o_mean),
            "max_pct": 100.0 * (1.0 - w_max / o_max)}
