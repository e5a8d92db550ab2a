"""``hystctl codegen``: portable C99 of a spec's controller or of a model file's inverse."""

from __future__ import annotations

from enum import StrEnum
from pathlib import Path
from typing import Annotated

import typer

from hystctl.cli.app import app, console, handle_errors, print_note
from hystctl.errors import InputError

__all__ = ["codegen"]


class Precision(StrEnum):
    """The generated arithmetic: ``double`` or ``float``."""

    float64 = "float64"
    float32 = "float32"


def _numbers(text: str | None, n: int, option: str) -> list[float] | None:
    if text is None:
        return None
    try:
        values = [float(x) for x in text.replace(" ", "").split(",")]
    except ValueError:
        values = []
    if len(values) != n:
        raise InputError(f"{option}: expected {n} comma-separated numbers, got {text!r}")
    return values


@app.command()
@handle_errors
def codegen(
    source: Annotated[Path, typer.Argument(
        help="An experiment spec (its controller, with its rig's or plant's limits) or a model "
             "file (its inverse as feedforward).", exists=True, dir_okay=False,
        show_default=False)],
    out: Annotated[Path, typer.Option("--out", help="Folder for NAME.h, NAME.c, "
                                      "NAME_selftest.c and NAME.json (created).",
                                      file_okay=False, show_default=False)],
    precision: Annotated[Precision, typer.Option(
        "--precision", help="Arithmetic of the generated step: float64 (double) or float32 "
        "(float, for single-precision FPUs).")] = Precision.float64,
    name: Annotated[str, typer.Option("--name", help="Prefix of the files and of every C "
                                      "symbol.")] = "hystctl_ctrl",
    run: Annotated[str | None, typer.Option("--run", help="The spec's run whose controller is "
                                            "generated (default: the first).")] = None,
    dt: Annotated[float | None, typer.Option("--dt", help="Model file: the sample time [s].",
                                             min=0.0)] = None,
    limits: Annotated[str | None, typer.Option("--limits", help="Model file: the command's "
                                               "range LO,HI (the model's input units).")] = None,
    safe: Annotated[float | None, typer.Option("--safe", help="Model file: the safe value, "
                                               "inside the range.")] = None,
    slew: Annotated[float | None, typer.Option("--slew", help="Model file: the largest rate of "
                                               "change, units per second (default: none).")
                    ] = None,
    normalization: Annotated[str | None, typer.Option(
        "--normalization", help="Model file: U_ZERO,U_SPAN,Y_ZERO,Y_RANGE, the normalized "
        "units the model was identified in (the DEA twin: 0.5,3,0,Y_RANGE).")] = None,
    samples: Annotated[int, typer.Option("--samples", help="Samples of the self-test vector.",
                                         min=8, max=100000)] = 256,
    check: Annotated[bool, typer.Option(
        "--check/--no-check", help="Compile the files with the system compiler (-std=c99 "
        "-Wall -Wextra -Werror) and run the self-test.")] = True,
) -> None:
    """Write portable C99 of a controller: one `.h`, one `.c`, a self-test vector.

    From a spec: its controller (none, feedforward, pi, combined with an MPIM or PI model;
    crpi_ff, crpi_split) with the limits, slew rates and safe values of its rig (or its plant's
    limits). From a model file: its inverse (an inverse-direction MPIM or PI evaluated, DIHC; a
    forward MPIM inverted exactly per sample; a forward PI by eqs. 16-18). No heap, the state
    in one struct; the step equals hystctl's compiled step (docs/codegen.md).
    """
    from hystctl import codegen as cg
    from hystctl.units import Normalization

    norm = _numbers(normalization, 4, "--normalization")
    plan = cg.plan_from_file(source, run=run, dt=dt, limits=_numbers(limits, 2, "--limits"),
                             safe=safe, slew=slew,
                             normalization=Normalization(*norm) if norm else None)
    made = cg.generate(plan, out, name=cg.render.check_name(name), precision=precision.value,
                       n_test=samples)
    con = console()
    kind = getattr(plan.controller, "kind", "")
    con.print(f"{kind} ({plan.step}, {precision.value}) from {source}: "
              + ", ".join(str(p) for p in made.files))
    if not check:
        return
    if cg.find_compiler() is None:
        print_note("no C compiler found (cc, gcc, clang or $CC): the files were not compiled "
                   "or self-tested")
        return
    lib = cg.compile_library(out, made.name)
    bad, worst = cg.Library(lib, made.manifest).selftest()
    if bad:
        raise InputError(f"codegen: the self-test of {made.source} failed on {bad} sample(s) "
                         f"(largest difference {worst:.3g}): the generated C does not compute "
                         "what hystctl computes; please report it")
    con.print(f"compiled with {' '.join(cg.CFLAGS)}: self-test {samples} samples, largest "
              f"difference {worst:.3g} ({lib.name})")
