"""The files of a family comparison (``hystctl compare --out DIR``), written whole or not at all.

``DIR/compare.csv``
    One row per family (:meth:`hystctl.identify.compare.Comparison.to_pandas`), full
    precision.
``DIR/compare.md``, ``DIR/compare.tex``
    The same ranking for reading (rounded), with the held-out scheme and, below the table, why
    each non-invertible model has no inverse.
``DIR/loops.png``, ``DIR/loops.pdf``
    :func:`hystctl.report.families.compare_figure`.
``DIR/models/<kind>.yaml``
    Every fitted model as a model file, its ``fit:`` block holding the in-sample and the
    held-out errors.

Everything is written into a staging folder beside ``DIR`` and moved into place at the end,
so a failure leaves no partial result.
"""

from __future__ import annotations

import os
import shutil
from pathlib import Path
from typing import Any

from hystctl.errors import InputError

__all__ = ["check_compare_out", "write_comparison", "display_frame", "FILES"]

#: what a comparison writes into its folder
FILES = ("compare.csv", "compare.md", "compare.tex", "loops.png", "loops.pdf", "models")


def check_compare_out(out: str | os.PathLike, *, force: bool = False) -> Path:
    """Refuse, before any work, a ``--out`` folder the comparison cannot or should not write.

    ``DIR`` may be new, an empty folder, or (with ``force``) a folder whose comparison files
    are replaced (other files are kept).
    """
    p = Path(out)
    if p.exists() and not p.is_dir():
        raise InputError(f"--out: {p} exists and is not a folder; give a folder path")
    if not p.parent.exists() and not p.exists():
        raise InputError(f"--out: folder {str(p.parent)!r} of {p} does not exist")
    if p.is_dir() and any(p.iterdir()) and not force:
        raise InputError(f"--out: {p} is not empty; choose a new folder or use --force to "
                         "replace the comparison's files in it")
    parent = p if p.is_dir() else p.parent
    if not os.access(parent, os.W_OK):
        raise InputError(f"--out: {parent} is not writable")
    return p


def display_frame(comparison):
    """The ranking as text-friendly columns (percentages, yes/no)."""
    df = comparison.to_pandas()
    out = df[["rank", "family", "status", "parameters", "heldout_rms_pct", "heldout_max_pct",
              "fit_rms_pct", "fit_max_pct", "fit_seconds"]].copy()
    out["invertible"] = ["" if v is None else ("yes" if v else "no") for v in df["invertible"]]
    out.columns = ["rank", "family", "status", "parameters", "held-out rms %",
                   "held-out max %", "fit rms %", "fit max %", "fit s", "invertible"]
    return out


def write_comparison(comparison, out: str | os.PathLike, *, fit_blocks: dict[str, dict[str, Any]],
                     unit_u: str = "", unit_y: str = "") -> dict[str, Path]:
    """Write the comparison's files (module docstring) into ``out``.

    Parameters
    ----------
    comparison : hystctl.identify.compare.Comparison
    out : path
        Checked by :func:`check_compare_out` before the work.
    fit_blocks : dict
        Per family, the ``fit:`` block of its model file (errors, data source, held-out).
    unit_u, unit_y : str
        Axis units of the figure.

    Returns
    -------
    dict
        ``{name: path}`` of what was written.
    """
    from hystctl.files.modelfile import save_model
    from hystctl.report.families import compare_figure
    from hystctl.report.figure import save
    from hystctl.report.tables import Block, write_table

    out = Path(out)
    stage = out.parent / f".{out.name}.staging-{os.getpid()}"
    if stage.exists():
        shutil.rmtree(stage)
    stage.mkdir()
    try:
        block = Block(f"Families ranked by held-out error ({comparison.held_out}; "
                      f"{comparison.n_train} training samples, {comparison.n_scored} scored)",
                      "tab:compare", display_frame(comparison))
        paths = write_table(comparison.to_pandas(), stage, "compare", [block])
        reasons = [f"- no inverse: {c.why_not}" for c in comparison.candidates if c.why_not]
        failed = [f"- {c.kind} (failed): {c.note}" for c in comparison.candidates
                  if c.status != "ok"]
        if reasons or failed:
            with open(paths["md"], "a", encoding="utf-8") as fh:
                fh.write("\n" + "\n".join(failed + reasons) + "\n")
        save(compare_figure(comparison, unit_u=unit_u, unit_y=unit_y), stage, "loops")
        (stage / "models").mkdir()
        for c in comparison.candidates:
            if c.model_ is not None:
                save_model(c.model_, stage / "models" / f"{c.kind}.yaml",
                           fit=fit_blocks.get(c.kind))
        written = {}
        if not out.exists():
            os.replace(stage, out)
        else:
            for name in FILES:
                target = out / name
                if target.is_dir():
                    shutil.rmtree(target)
                os.replace(stage / name, target)
            shutil.rmtree(stage)
        for name in FILES:
            written[name] = out / name
        return written
    except BaseException:
        shutil.rmtree(stage, ignore_errors=True)
        raise
