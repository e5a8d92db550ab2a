"""Time per call of the generated C step, beside the project's compiled step, same inputs.

For each generated controller (``hystctl codegen``; DEA two-level kinds with the Table I MPIM,
the exact inverse of a forward MPIM, the PI inverse of eqs. 16-18, the piezo CRPI compensator
in its inverses, with the coupling network), in double and float: nanoseconds per call of
``NAME_step`` in a C loop over 100,000 samples (``clock_gettime`` inside the library, no
Python in the loop), and per sample of the project's compiled step on the same samples
(:func:`hystctl.codegen.reference_commands`, numba, the loop's slew-and-clip included), best
of 5 each, their ratio, and the largest difference of the outputs. The float32 build's
difference after 100,000 samples shows how its rounding accumulates (the PI's integral).

Targets: every generated step within 2x of the compiled step's time per sample, and below
5 us per call (10 % of a 20 kHz period) on this machine.
"""

from __future__ import annotations

import tempfile
from pathlib import Path

import _pin  # noqa: F401  (first: pins threads and the core)
import numpy as np

from hystctl import codegen
from hystctl.controllers import make_controller
from hystctl.models import MPIM, CouplingNetwork, CRPIModel, PIModel, RDPIModel, Signal
from hystctl.plants import PLANTS

N = 100_000
TARGET_RATIO = 2.0
TARGET_NS = 5000.0
TABLE_I = dict(thresholds=[0.0, 0.1, 0.2, 0.4, 0.9],
               weights=[-0.7243, -0.1067, -0.1150, -0.0415, -0.0435],
               poly=[-0.2657, 2.1901, 0.0012])


def _dea(kind, **kw):
    plant = PLANTS.cls("dea_twin")()
    if kind in ("feedforward", "combined"):
        kw.setdefault("model", MPIM(**TABLE_I, direction="inverse"))
    c = make_controller(kind, dt=1e-3, limits=(0.5, 3.5), normalization=plant.normalization,
                        **kw)
    return codegen.plan_for(c, plant, 1e-3)


def _file(tmp, model, lim):
    from hystctl.files.modelfile import save_model

    path = Path(tmp) / f"{id(model)}.yaml"
    save_model(model, path)
    return codegen.plan_from_model_file(path, dt=1e-4, limits=lim, safe=lim[0])


def _crpi(kind, inverse):
    from hystctl.controllers.crpi_ff import CRPICompensator, CRPISplit
    from hystctl.plants.piezo_twin import PiezoTwin

    rng = np.random.default_rng(0)
    net = CouplingNetwork(w_in=rng.normal(size=(4, 2)), b_in=rng.normal(size=4),
                          w_out=0.1 * rng.normal(size=4), b_out=0.01,
                          input_offset=[50, 0], input_scale=[50, 60])
    h1 = RDPIModel(thresholds=[0, 5, 10, 20, 45], weights=[0.6, 0.15, 0.1, 0.05, 0.02],
                   slopes=[1e-5, -2e-6, 3e-6, 1e-6, -1e-6], bias=0.1)
    h2 = RDPIModel(thresholds=[0, 20, 40], weights=[-0.014, -0.002, 0.001],
                   slopes=[1e-6, 0, 0], input=Signal("F", "N"))
    cls = CRPICompensator if kind == "crpi_ff" else CRPISplit
    c = cls(model=CRPIModel(h1=h1, h2=h2, coupling=net), inverse=inverse, dt=1e-4,
            limits={"u": (-30.0, 150.0), "F": (-100.0, 100.0)})
    return codegen.plan_for(c, PiezoTwin(), 1e-4)


def main() -> int:
    _pin.header("bench_codegen")
    tmp = tempfile.mkdtemp(prefix="hystctl-bench-codegen-")
    cases = {
        "none (DEA)": lambda: _dea("none"),
        "pi (DEA eq. 8)": lambda: _dea("pi"),
        "feedforward DIHC (MPIM)": lambda: _dea("feedforward"),
        "combined DIHC + PI": lambda: _dea("combined"),
        "feedforward, forward MPIM exact": lambda: _file(
            tmp, MPIM(**TABLE_I, direction="forward"), (-0.2, 1.2)),
        "feedforward, PI eqs. 16-18": lambda: _file(
            tmp, PIModel(thresholds=[0, 5, 10, 15, 20, 25, 45],
                         weights=[0.4, 0.05, 0.04, 0.03, 0.02, 0.01, 0.01]), (0.0, 100.0)),
        "crpi_ff analytic (eqs. 19-21)": lambda: _crpi("crpi_ff", "analytic"),
        "crpi_ff exact": lambda: _crpi("crpi_ff", "exact"),
        "crpi_ff linear": lambda: _crpi("crpi_ff", "linear"),
        "crpi_split analytic": lambda: _crpi("crpi_split", "analytic"),
        "crpi_split exact": lambda: _crpi("crpi_split", "exact"),
    }
    ok = True
    print(f"{'controller':34s} {'prec':7s} {'C ns/call':>10s} {'numba ns':>9s} {'ratio':>6s} "
          f"{'max |du|':>9s} {'of FS':>8s}")
    for label, make in cases.items():
        plan = make()
        ref, ys = codegen.test_inputs(plan, N, seed=11)
        u_ref, _, _ = codegen.reference_commands(plan, ref, ys)  # compiles once
        t_ref = _pin.best_of(lambda p=plan, r=ref, y=ys: codegen.reference_commands(p, r, y),
                             5) / N
        for precision in ("float64", "float32"):
            folder = Path(tmp) / f"{abs(hash(label))}_{precision}"
            made = codegen.generate(plan, folder, name="bench", precision=precision, n_test=16)
            lib = codegen.Library(codegen.compile_library(folder, "bench"), made.manifest)
            best = np.inf
            for _ in range(5):
                lib.reset()
                best = min(best, lib.time_ns(ref, ys))
            lib.reset()
            u, _ = lib.run(ref, ys)
            d = codegen.compare(u, u_ref, plan)
            ratio = best / (t_ref * 1e9)
            met = ratio <= TARGET_RATIO and best <= TARGET_NS
            ok &= met
            print(f"{label:34s} {precision:7s} {best:10.1f} {t_ref * 1e9:9.1f} {ratio:6.2f} "
                  f"{d['max_abs']:9.2g} {d['max_fs']:8.2g}{'' if met else '  (missed)'}")
    print(f"targets: <= {TARGET_RATIO:g}x the compiled step and <= {TARGET_NS:g} ns per call: "
          f"{'met' if ok else 'MISSED'}")
    return 0 if ok else 1


if __name__ == "__main__":
    raise SystemExit(main())
