"""Writing the C: a :class:`~hystctl.codegen.plan.Plan` through the jinja2 templates.

The templates (``hystctl/codegen/templates``) are the C, with the plan's numbers filled in and
the branches the parameters do not take left out (an evaluated DIHC carries no solver, a
feedforward without PI no integral): the code reads like the equations it computes. Every
number is written with 17 significant digits (``repr``), so the C's ``double`` constants are
the project's, bit for bit; in ``float`` they are the nearest float32, as ``numpy.float32``
rounds them.

Files written into ``out`` (``NAME`` is ``--name``):

``NAME.h``, ``NAME.c``
    the controller: its state struct, ``NAME_init``, ``NAME_step``, ``NAME_safe``, the limits;
``NAME_selftest.c``
    the self-test vector (inputs and the project's outputs) and ``int NAME_selftest(double *)``;
``NAME.json``
    what was generated from what (sizes, precision, limits, source file and its SHA-256).
"""

from __future__ import annotations

import json
import math
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from hystctl.codegen.plan import PRECISIONS, Plan
from hystctl.errors import InputError

__all__ = ["generate", "Generated", "c_number", "TOLERANCES", "tolerance", "check_name"]

#: the equality the generated step is held to, per precision, per command:
#: |u - u_ref| <= abs + fs (hi - lo), an absolute bound and one relative to the full scale
TOLERANCES = {"float64": (1e-12, 0.0), "float32": (0.0, 1e-5)}


def tolerance(plan: Plan, precision: str) -> np.ndarray:
    """The largest difference allowed per command (:data:`TOLERANCES`), command units."""
    a, fs = TOLERANCES[precision]
    return a + fs * (plan.hi - plan.lo)

_NAME = re.compile(r"^[A-Za-z_][A-Za-z0-9_]{0,40}$")


@dataclass(frozen=True)
class Generated:
    """The files of one generated controller."""

    header: Path
    source: Path
    selftest: Path
    manifest: Path
    name: str
    precision: str

    @property
    def files(self) -> tuple[Path, ...]:
        """Every file written."""
        return (self.header, self.source, self.selftest, self.manifest)


def check_name(name: str) -> str:
    """A C identifier prefix, or raise naming what is wrong."""
    if not _NAME.match(name or ""):
        raise InputError(f"--name: {name!r} is not a C identifier prefix (letters, digits, _; "
                         "not starting with a digit; at most 41 characters)")
    return name


def c_number(x) -> str:
    """``x`` as a C floating literal that reads back as the same double (17 digits)."""
    x = float(x)
    if math.isnan(x):
        return "NAN"
    if math.isinf(x):
        return "INFINITY" if x > 0 else "-INFINITY"
    text = repr(x)
    if "e" not in text and "." not in text and "inf" not in text:
        text += ".0"
    return text


def _list(values) -> str:
    return ", ".join(c_number(v) for v in np.ravel(values))


def _environment():
    import jinja2

    return jinja2.Environment(
        loader=jinja2.PackageLoader("hystctl.codegen", "templates"),
        undefined=jinja2.StrictUndefined,
        trim_blocks=True,
        lstrip_blocks=True,
        keep_trailing_newline=True,
        autoescape=False,  # noqa: S701 - C source, not HTML
    )


def _two_level_context(plan: Plan, name: str, precision: str) -> dict:
    from hystctl.controllers.two_level import FF_EVAL, FF_INVERT

    p = plan.params
    mode = {FF_EVAL: "eval", FF_INVERT: "invert"}.get(int(p["ff_mode"]), "none")
    m = int(np.size(p["ff_r"]))
    fmt = {k: (_list(v) if isinstance(v, np.ndarray) else
               (str(int(v)) if isinstance(v, bool | int | np.integer) and k in ("y_index",)
                else c_number(v) if not isinstance(v, bool) else str(int(v))))
           for k, v in p.items()}
    model = getattr(plan.controller, "model", None)
    what = getattr(model, "kind", "")
    notes = {
        "eval": f"FF: the inverse-direction {what} model evaluated on r_n (DIHC).",
        "invert": f"FF: the forward {what} model inverted exactly per sample.",
        "none": "FF: none.",
    }
    u_name = plan.commands[0]
    return dict(
        p=fmt, mode=mode, one_sided=bool(p["ff_one_sided"]), use_pi=bool(p["use_pi"]), m=m,
        m_state=max(m, 1), ff_note=notes[mode],
        y_name=plan.outputs[int(p["y_index"])],
        u_unit=plan.units.get(u_name, ""), y_unit=plan.units.get(plan.outputs[0], ""),
        reference="hystctl.controllers.two_level.two_level_step",
        extra_types="",
        state_fields=[
            f"{name}_real integral;   /* I(k-1), the PI's integral (DEA eq. 8) */",
            *([f"{name}_real integral_lo;  /* what the float integral drops (Kahan) */"]
              if PRECISIONS[precision] == "float" else []),
            f"{name}_real v_ff_prev;  /* the exact inverse's last solution */",
            f"{name}_real s[{max(m, 1)}];       /* the feedforward's operator states */",
        ],
    )


def _crpi_context(plan: Plan, name: str) -> dict:
    from hystctl.controllers.crpi_ff import INVERSES
    from hystctl.models.lanes import LANES, exp_constants

    p = plan.params
    mode = INVERSES[int(p["mode"])]
    split = float(p["rho"]) > 0.0
    use_net = bool(p["use_net"]) and mode != "linear"
    fmt = {k: (_list(v) if isinstance(v, np.ndarray) else c_number(v))
           for k, v in p.items() if not isinstance(v, bool | int | np.integer)}
    fmt["i_fm"] = str(int(p["i_fm"]))
    parts = []
    if mode != "linear":
        parts.append(dict(id="H1", m=int(np.size(p["r1"])), r=_list(p["r1"]), k=_list(p["k1"]),
                          a=_list(p["a1"]), r0=_list(p["r01"]), w0=_list(p["w01"]),
                          ca=_list(p["ca1"]), ck=_list(p["ck1"]),
                          bias=c_number(p["b1"]), alpha=c_number(p["alpha1"]),
                          what="H1: displacement from the voltage"))
    parts.append(dict(id="H2", m=int(np.size(p["r2"])), r=_list(p["r2"]), k=_list(p["k2n"]),
                      a=_list(p["a2n"]), r0=_list(p["r02"]), w0=_list(p["w02"]),
                      ca=_list(p["ca2"]), ck=_list(p["ck2"]),
                      bias=c_number(p["b2n"]), alpha=c_number(p["alpha2"]),
                      what="-H2: (minus) displacement from the load"))
    m_max = max(int(np.size(p["r1"])), int(np.size(p["r2"])))
    net = dict(n=int(np.size(p["net_a"])), units=int(p["net_n"]),
               a=_list(p["net_a"]), b=_list(p["net_b"]), c=_list(p["net_c"]),
               w=_list(p["net_w"]), d=c_number(p["net_d"]),
               kp=c_number(p["net_kp"]), kb=c_number(p["net_kb"]),
               form="plain" if float(p["net_kb"]) == 0.0 else "product", lanes=LANES,
               exp={k: c_number(v) for k, v in exp_constants().items()})
    NAME = name.upper()
    extra = (
        "/* the state of one rate-dependent PI part (piezo eq. 6) and of its inverse's rate "
        "estimator */\n"
        f"#define {NAME}_M_MAX {m_max}\n"
        "typedef struct {\n"
        f"    {name}_real p[{NAME}_M_MAX];   /* operator states p_i (eq. 4) */\n"
        f"    {name}_real u_prev;          /* the last input (NaN: none yet) */\n"
        f"    {name}_real d_prev;          /* its rate estimate [input units/s] */\n"
        f"    {name}_real q0[{NAME}_M_MAX];  /* the zero-rate inverse's operator states */\n"
        f"    {name}_real x_prev;          /* the zero-rate inverse's last output */\n"
        f"    {name}_real dh_prev;         /* its rate: the inverse's rate estimate */\n"
        f"}} {name}_rdpi_state;\n\n"
    )
    kind = getattr(plan.controller, "kind", "crpi_ff")
    note = (f"kind {kind}, inverse {mode}"
            + (", coupling network" if use_net else ", no coupling term"))
    return dict(
        p=fmt, mode=mode, split=split, h2_rate_free=bool(p["h2_rate_free"]), use_net=use_net,
        net=net, parts=parts, ff_note=note,
        u_unit=plan.units.get("u", "V"),
        reference="hystctl.controllers.crpi_ff.crpi_ff_step",
        extra_types=extra,
        state_fields=[
            f"{name}_rdpi_state h1;  /* H1, the voltage's part */",
            f"{name}_rdpi_state h2;  /* -H2, the load's part (negated: increasing) */",
            f"{name}_real u_prev;    /* the last voltage u(k-1) */",
        ],
    )


def _rows(a: np.ndarray, fmt) -> str:
    return ",\n".join("    { " + ", ".join(fmt(v) for v in row) + " }" for row in a)


def generate(plan: Plan, out: str | Path, *, name: str = "hystctl_ctrl",
             precision: str = "float64", n_test: int = 256, seed: int = 0) -> Generated:
    """Write the controller of ``plan`` as C99 into the folder ``out`` (module docstring).

    Parameters
    ----------
    plan : Plan
    out : str or Path
        The folder (created; the files are replaced).
    name : str
        Prefix of the files and of every C symbol.
    precision : {"float64", "float32"}
        ``double`` or ``float`` arithmetic.
    n_test : int
        Samples of the self-test vector.
    seed : int
        Its random references and measurements (:func:`hystctl.codegen.check.test_inputs`).

    Returns
    -------
    Generated
    """
    from hystctl import __version__
    from hystctl.codegen.check import reference_commands, test_inputs
    from hystctl.safeio import atomic_write_all

    check_name(name)
    if precision not in PRECISIONS:
        raise InputError(f"--precision: {precision!r} is not valid; use "
                         f"{' or '.join(PRECISIONS)}")
    ctype = PRECISIONS[precision]
    NAME = name.upper()
    src = {"file": "?", "sha256": "?" * 16, "run": None, **plan.source}
    ctx = dict(
        name=name, NAME=NAME, guard=f"{NAME}_H", version=__version__, source=src,
        ctype=ctype, precision=precision, plan=plan,
        refs=", ".join(f"r_{o}" for o in plan.outputs[:plan.n_ref]) or "r",
        outputs=", ".join(plan.outputs), commands=", ".join(plan.commands),
        ts=c_number(plan.dt), lo=_list(plan.lo), hi=_list(plan.hi), slew=_list(plan.slew),
        safe=_list(plan.safe), ident=plan.identity(),
        slew_note="units per sample: the declared rate times Ts" if np.all(
            np.isfinite(plan.slew)) else "INFINITY: no slew limit",
    )
    ctx.update(_two_level_context(plan, name, precision) if plan.step == "two_level"
               else _crpi_context(plan, name))
    kind = getattr(plan.controller, "kind", "")
    ctx["title"] = f"hystctl controller {kind} ({plan.step}), {ctype}"
    env = _environment()
    header = env.get_template("controller.h.j2").render(**ctx)
    source = env.get_template("controller.c.j2").render(**ctx)
    ref, ys = test_inputs(plan, n_test, seed)
    u, _, _ = reference_commands(plan, ref, ys)
    tol_abs, tol_fs = TOLERANCES[precision]
    selftest = env.get_template("selftest.c.j2").render(
        **ctx, n=n_test, seed=seed, tol=_list(tolerance(plan, precision)),
        tol_words=(f"{tol_abs:g} (absolute)" if tol_abs else f"{tol_fs:g} of the full scale "
                   "hi - lo"),
        r_rows=_rows(ref, c_number), y_rows=_rows(ys, c_number), u_rows=_rows(u, c_number))
    manifest = {
        "name": name, "precision": precision, "ctype": ctype, "step": plan.step,
        "controller": kind, "id": plan.identity(), "n_ref": plan.n_ref, "n_out": plan.n_out,
        "n_cmd": plan.n_cmd,
        "preview": plan.preview, "dt": plan.dt, "commands": list(plan.commands),
        "outputs": list(plan.outputs), "units": plan.units,
        "lo": plan.lo.tolist(), "hi": plan.hi.tolist(),
        "slew_per_sample": [float(x) if np.isfinite(x) else None for x in plan.slew],
        "safe": plan.safe.tolist(), "selftest": {"samples": n_test, "seed": seed,
                                                 "tolerance": tolerance(plan, precision).tolist()},
        "source": src, "hystctl": __version__,
    }
    out = Path(out)
    files = {
        f"{name}.h": header,
        f"{name}.c": source,
        f"{name}_selftest.c": selftest,
        f"{name}.json": json.dumps(manifest, indent=2) + "\n",
    }
    from hystctl.safeio import io_errors

    with io_errors(out, "create the output folder"):
        out.mkdir(parents=True, exist_ok=True)
    atomic_write_all(out, files)
    return Generated(out / f"{name}.h", out / f"{name}.c", out / f"{name}_selftest.c",
                     out / f"{name}.json", name, precision)
