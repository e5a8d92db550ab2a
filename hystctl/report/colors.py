"""One colour per controller (or model), the same in every figure hystctl draws.

A controller's colour depends on its name only: the names the papers' experiments use have
fixed colours, any other name gets one of the remaining colours of matplotlib's ``tab10`` cycle
by a stable hash of the name (CRC-32, not Python's per-process ``hash``), so two figures, two
runs or two machines never disagree.
"""

from __future__ import annotations

import zlib

__all__ = ["color_of", "FIXED"]

# matplotlib's tab10, written out so that no figure depends on the rc cycle
_TAB10 = ("#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2",
          "#7f7f7f", "#bcbd22", "#17becf")

#: the experiments' controller and model names with their colours
FIXED = {
    "none": _TAB10[7], "feedforward": _TAB10[0], "combined": _TAB10[3], "pi": _TAB10[2],
    "ilc": _TAB10[4], "hammerstein_ff": _TAB10[5], "analytic": _TAB10[0], "exact": _TAB10[1],
    "split": _TAB10[3], "split_exact": _TAB10[6], "measured": "#555555",
}

_FREE = tuple(c for c in _TAB10 if c not in {FIXED[k] for k in ("none", "feedforward",
                                                                 "combined", "pi")})


def color_of(name: str) -> str:
    """The colour of a controller or model name (module docstring)."""
    name = str(name)
    if name in FIXED:
        return FIXED[name]
    return _FREE[zlib.crc32(name.encode()) % len(_FREE)]
