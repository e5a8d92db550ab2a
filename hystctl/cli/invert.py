"""``hystctl invert``: a model's inverse, written as a model file."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from hystctl.cli.app import Force, InvertMethod, app, console, handle_errors
from hystctl.cli.options import check_out
from hystctl.cli.output import model_tables
from hystctl.errors import InputError

__all__ = ["invert"]


@app.command()
@handle_errors
def invert(
    model_file: Annotated[
        Path, typer.Argument(help="Model file (YAML) to invert.", exists=True, dir_okay=False,
                             show_default=False)
    ],
    out: Annotated[Path, typer.Option("--out", help="Inverse model file to write.")],
    method: Annotated[
        InvertMethod,
        typer.Option("--method",
                     help="auto: analytic for pi/rdpi, numerical for mpim, gpi, preisach, "
                          "bouc_wen."),
    ] = InvertMethod.auto,
    input_range: Annotated[
        str | None,
        typer.Option("--input-range",
                     help="LO,HI: check invertibility on this range of the model's input."),
    ] = None,
    force: Force = False,
) -> None:
    """Invert a model and write the inverse as a model file.

    PI: analytic (piezo eqs. 16-18); rate-dependent PI: analytic, evaluated online
    (eqs. 19-21); MPIM, generalized PI, Preisach, Bouc-Wen: exact numerical inverse. A model
    whose inverse does not exist is refused with the operator, level or input range at fault.
    """
    check_out(out, not_same_as=model_file, force=force)
    rng = None
    if input_range is not None:
        parts = input_range.replace(",", " ").split()
        try:
            rng = tuple(float(p) for p in parts)
        except ValueError:
            rng = ()
        if len(rng) != 2 or not rng[0] < rng[1]:
            raise InputError(f"--input-range: expected LO,HI with LO < HI, got {input_range!r}")

    from hystctl.files.modelfile import load_model, save_model

    m = load_model(model_file)
    from hystctl.errors import NotInvertibleError
    from hystctl.inverse import check_invertible
    from hystctl.inverse import invert as invert_model

    try:
        check_invertible(m, input_range=rng)
        inv = invert_model(m, method=method.value, input_range=rng)
    except NotInvertibleError as exc:
        raise NotInvertibleError(f"{model_file}: cannot invert: {exc.message}") from None
    save_model(inv, out)
    con = console()
    for t in model_tables(inv):
        con.print(t)
    con.print(f"wrote {out} (inverse of {model_file})")
