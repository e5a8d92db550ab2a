"""The piezo paper's identification stage of a spec: H1 (PI and RDPI), H2, lambda, CRPI.

A spec's ``model: {kind: identify_crpi, ...}`` drives the plant open loop as the paper does
(Sect. 2.2.2 and 3) and identifies every model of the CRPI (eq. 9), in physical units::

    model:
      kind: identify_crpi
      excitation: {kind: sine, amplitude: 50, frequency: 2.5, phase: 0}   # u [V], F = 0
      duration: 0.2                        # u = 50 sin(5 pi t), 0 <= t < 0.2 s
      load: {kind: sine, amplitude: 60, frequency: 2.5, phase: 0}         # F [N], u = 0
      coupling:                            # lambda's data: each pair run three times
        - {u: {...}, F: {...}}             #   (u and F together, u alone, F alone)
      thresholds: [0, 5, 10, 15, 20, 25, 45]     # H1 (Table 2's)
      load_thresholds: [0, 10, 20, 30, 40]       # H2
      network: {hidden: 6, training: lbfgs, compare: true}

1. ``u`` alone: the classical PI (eq. 5) and the rate-dependent PI (eq. 6) by linear least
   squares with the fixed thresholds (:func:`hystctl.identify.fit`), on the pairs
   ``(u(k), z(k+1))``: the sensor reads ``z(k)`` before ``u(k)`` acts.
2. ``F`` alone: ``H2`` (eq. 7) as a rate-dependent PI model of ``F``.
3. the coupling pairs: ``lambda = z(u, F) - z(u, 0) - z(0, F)`` (the paper's "difference
   between the displacement under the coupling action and the displacement under u(t) and
   F(t) separately"), every 4th sample ("selecting data from the samples"), to the network of
   eq. 8 (:func:`hystctl.identify.network.train_network`; with ``compare: true`` the paper's
   steepest descent is trained on the same data too, for the record).
4. ``CRPI = H1 (RDPI) + H2 + lambda``: the model the spec's runs use (``model.yaml``).

Written to the output folder: ``model.yaml`` (CRPI), ``pi.yaml``, ``rdpi.yaml``, ``h2.yaml``,
``coupling.yaml``, ``fit.json`` (every fit's errors and the training comparison) and the data
``data.csv`` (``u`` alone), ``data_load.csv`` (``F`` alone), ``data_coupling.csv``. The
displacement column is ``y`` (the plant's output, the paper's ``z``); ``data_coupling.csv``
has ``y`` (u and F together), ``y_u`` (u alone), ``y_F`` (F alone) and ``lambda``.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Annotated, Any, Literal, Union

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from hystctl.errors import HystctlError, SpecError
from hystctl.noise import derive_seed
from hystctl.resources import (
    BYTES_PER_VALUE,
    RunSize,
    check_operators,
    check_runs_size,
    size_signal,
)
from hystctl.signals import SIGNALS
from hystctl.spec import builders
from hystctl.stages.base import ModelStage

__all__ = ["CRPIStageSpec", "CRPIStage", "STAGE", "identify_crpi", "check_crpi_stage",
           "coupling_data", "STAGE_KIND", "FILES"]

#: the ``model.kind`` of this stage
STAGE_KIND = "identify_crpi"
#: the files the stage writes in its folder, in the order they are put in place (model.yaml last)
FILES = ("pi.yaml", "rdpi.yaml", "h2.yaml", "coupling.yaml", "fit.json", "data.csv",
         "data_load.csv", "data_coupling.csv", "model.yaml")

_kinds = tuple(SIGNALS.cls(k) for k in SIGNALS)
_Signal = Annotated[_kinds[0] if len(_kinds) == 1 else Union[_kinds],  # noqa: UP007
                    Field(discriminator="kind")]


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid")


class CouplingRunSpec(_Strict):
    """One pair of signals of the coupling data (each run together, and each alone)."""

    u: _Signal
    F: _Signal


class NetworkSpec(_Strict):
    """The coupling network and its training (:mod:`hystctl.identify.network`)."""

    hidden: int = Field(default=6, ge=1, le=64)
    training: Literal["lbfgs", "sdbp"] = "lbfgs"
    compare: bool = Field(default=False, description="also train the other method, for the record")
    max_iter: int | None = Field(default=None, ge=1)
    form: Literal["product", "plain"] = Field(
        default="product", description="product: lambda = 0 when u = 0 or F = 0 (the paper's "
        "definition); plain: eq. 8 as printed (hystctl.models.network)")
    restarts: int = Field(default=6, ge=1, le=64, description="seeded L-BFGS restarts")
    sdbp_epochs: int = Field(default=5000, ge=1)
    stride: int = Field(default=4, ge=1, description="every stride-th sample is trained on")


class CRPIStageSpec(_Strict):
    """``model: {kind: identify_crpi}`` (module docstring)."""

    kind: Literal["identify_crpi"]
    excitation: _Signal
    duration: float = Field(gt=0, description="s, of every identification run")
    load: _Signal
    coupling: list[CouplingRunSpec] = Field(min_length=1)
    thresholds: list[float] = Field(default=[0.0, 5.0, 10.0, 15.0, 20.0, 25.0, 45.0])
    load_thresholds: list[float] = Field(default=[0.0, 10.0, 20.0, 30.0, 40.0])
    network: NetworkSpec = Field(default_factory=NetworkSpec)


def _signals(stage: CRPIStageSpec):
    yield ("model", "excitation"), "u", stage.excitation
    yield ("model", "load"), "F", stage.load
    for i, c in enumerate(stage.coupling):
        yield ("model", "coupling", i, "u"), "u", c.u
        yield ("model", "coupling", i, "F"), "F", c.F


class CRPIStage(ModelStage):
    """``model: {kind: identify_crpi, ...}`` (module docstring) as a
    :class:`hystctl.stages.base.ModelStage`: its registry entry is :data:`STAGE`."""

    kind = STAGE_KIND
    spec = CRPIStageSpec
    files = FILES

    def signals(self, stage):
        return [(path, sig) for path, _, sig in _signals(stage)]

    def finite_fields(self, stage):
        return [(("model", "duration"), stage.duration)]

    def size(self, loaded, stage, overrides) -> float:
        """Every signal over the stage's ``duration``, ``2 + 3 x coupling`` open-loop runs,
        and its operators (refused past :mod:`hystctl.resources`); the bytes of its data files."""
        doc, dt = loaded.doc, loaded.spec.dt
        biggest, where = None, ""
        for at, _, sig in _signals(stage):
            own = sig.own_duration()
            size = size_signal(float(own) if own is not None else stage.duration, dt, sig,
                               columns=4)
            if own is None:
                at = ("model", "duration")
            if biggest is None or not size.samples_per_run <= biggest.samples_per_run:
                biggest, where = size, f"{doc.where(at)}: {'.'.join(str(p) for p in at)}"
        runs = 2 + 3 * len(stage.coupling)
        n = biggest.samples_per_run
        total = RunSize(n, runs, 4, n * runs, n * runs * 4 * BYTES_PER_VALUE,
                        biggest.memory_bytes)
        check_runs_size(biggest, where=where, overrides=overrides, error=SpecError)
        check_runs_size(total, where=f"{doc.where(('model', 'coupling'))}: model.coupling",
                        overrides=overrides, error=SpecError)
        for key in ("thresholds", "load_thresholds"):
            check_operators(len(getattr(stage, key)), overrides=overrides, error=SpecError,
                            where=f"{doc.where(('model', key))}: model.{key}")
        return total.bytes_to_write

    def check(self, loaded, stage, plant=None) -> None:
        if plant is None:
            plant = builders.build_plant(loaded.spec.plant, where=loaded.where("plant"),
                                         search=loaded.path.resolve().parent)
        check_crpi_stage(loaded, plant)

    def run(self, loaded, *, plant=None, out=None):
        return identify_crpi(loaded, plant=plant, out=out)


def check_crpi_stage(loaded, plant) -> None:
    """The stage's checks before anything runs: a plant with a load, signals inside its range.

    Raises
    ------
    SpecError
        ``file:line: field: message``.
    """
    doc = loaded.doc
    names = plant.input_names
    if "F" not in names or "u" not in names:
        raise SpecError(f"{doc.where(('model', 'kind'))}: model.kind: identify_crpi identifies "
                        f"a model of voltage u and load F; plant {plant.kind} has inputs "
                        f"{', '.join(names)} (no load)")
    lim = plant.input_limits
    dt = loaded.spec.dt
    for path, name, sig in _signals(loaded.spec.model):
        _, v = builders.build_signal(sig, loaded.spec.model.duration, dt)
        lo, hi = lim[name]
        unit = plant.inputs[names.index(name)].unit
        if v.min() < lo - 1e-9 or v.max() > hi + 1e-9:
            raise SpecError(f"{doc.where(path)}: {'.'.join(str(p) for p in path)}: spans "
                            f"[{v.min():.4g}, {v.max():.4g}] {unit}, outside the plant's range "
                            f"[{lo:g}, {hi:g}] {unit}")


def _run(plant, u, F, dt, seed):
    y, _ = plant.respond(np.column_stack([u, F]), dt, seed=seed)
    return y[:, 0]


def coupling_data(loaded, plant, seeds=None):
    """The coupling network's training data of a stage (step 3 of the module docstring).

    Returns
    -------
    (u, F, lambda) : tuple of ndarray
        The pairs ``(u(k), F(k)) -> lambda(k + 1)`` of every coupling run, concatenated.
    rows : list
        Per run ``(u, F, y both, y u alone, y F alone, lambda)``.
    """
    spec = loaded.spec
    stage = spec.model
    if seeds is None:
        # the stage's seeds: after the two runs of step 1 and 2
        seeds = iter(derive_seed(spec.seed, 0, i) for i in range(2, 10_000))
    cu, cf, cl, rows = [], [], [], []
    for c in stage.coupling:
        uu = builders.build_signal(c.u, stage.duration, spec.dt)[1]
        ff = builders.build_signal(c.F, stage.duration, spec.dt)[1]
        if uu.size != ff.size:
            raise SpecError(f"{loaded.where('model', 'coupling')}: model.coupling: u and F "
                            "must have the same length")
        both = _run(plant, uu, ff, spec.dt, next(seeds))
        alone_u = _run(plant, uu, np.zeros_like(ff), spec.dt, next(seeds))
        alone_f = _run(plant, np.zeros_like(uu), ff, spec.dt, next(seeds))
        lam = both - alone_u - alone_f
        cu.append(uu[:-1])
        cf.append(ff[:-1])
        cl.append(lam[1:])
        rows.append((uu, ff, both, alone_u, alone_f, lam))
    return (np.concatenate(cu), np.concatenate(cf), np.concatenate(cl)), rows


def identify_crpi(loaded, *, plant=None, out: Path | None = None):
    """Run the stage (module docstring); returns the CRPI's :class:`FitResult`."""
    from hystctl.identify import fit
    from hystctl.identify.network import train_network
    from hystctl.identify.result import FitResult, errors
    from hystctl.models import CRPIModel, Signal
    t_start = time.perf_counter()
    spec = loaded.spec
    stage = spec.model
    if plant is None:
        plant = builders.build_plant(spec.plant, where=loaded.where("plant"),
                                     search=loaded.path.resolve().parent)
    check_crpi_stage(loaded, plant)
    dt = spec.dt
    unit = plant.outputs[0].unit

    def sig(s):
        return builders.build_signal(s, stage.duration, dt)[1]

    seeds = iter(derive_seed(spec.seed, 0, i) for i in range(10_000))
    u = sig(stage.excitation)
    zero = np.zeros_like(u)
    z_u = _run(plant, u, zero, dt, next(seeds))
    F = sig(stage.load)
    z_f = _run(plant, np.zeros_like(F), F, dt, next(seeds))
    v_sig, f_sig, z_sig = Signal("u", "V"), Signal("F", "N"), Signal("y", unit)
    info: dict[str, Any] = {}
    try:
        fits = {}
        for kind in ("pi", "rdpi"):
            fits[kind] = fit(kind, u[:-1], z_u[1:], thresholds=stage.thresholds, dt=dt,
                             input=v_sig, output=z_sig)
        fits["h2"] = fit("rdpi", F[:-1], z_f[1:], thresholds=stage.load_thresholds, dt=dt,
                         input=f_sig, output=z_sig)
    except HystctlError as exc:
        raise SpecError(f"{loaded.where('model')}: model: {exc.message}") from None
    for k, r in fits.items():
        info[k] = r.to_dict()
    (cu, cf, cl), rows = coupling_data(loaded, plant, seeds)
    net_spec = stage.network
    sl = slice(None, None, net_spec.stride)
    lam_sig = Signal("lambda", unit)
    trained = {}
    methods = [net_spec.training]
    if net_spec.compare:
        methods.append("sdbp" if net_spec.training == "lbfgs" else "lbfgs")
    for method in methods:
        it = net_spec.max_iter if method == net_spec.training else None
        if method == "sdbp":
            it = net_spec.sdbp_epochs if it is None else it
        trained[method] = train_network(cu[sl], cf[sl], cl[sl], n_hidden=net_spec.hidden,
                                        method=method, seed=derive_seed(spec.seed, 1),
                                        max_iter=it, form=net_spec.form,
                                        restarts=net_spec.restarts, output=lam_sig)
        res = trained[method]
        e_all = np.abs(res.model_.predict(np.column_stack([cu, cf]))[0] - cl)
        info[f"network_{method}"] = {**res.to_dict(), "rms_all": float(np.sqrt(np.mean(
            e_all ** 2))), "max_all": float(e_all.max()), "n_train": int(cu[sl].size),
            "n_all": int(cu.size)}
    net = trained[net_spec.training].model_
    crpi = CRPIModel(h1=fits["rdpi"].model_, h2=fits["h2"].model_, coupling=net,
                     output=z_sig, notes="piezo eq. 9: H1 (rdpi) + H2 (rdpi on F) + lambda "
                     "(eq. 8), identified by hystctl's identify_crpi stage")
    # the CRPI's errors on the coupling runs it was trained on (u and F together)
    x_all = np.concatenate([np.column_stack([r[0][:-1], r[1][:-1]]) for r in rows])
    z_all = np.concatenate([r[2][1:] for r in rows])
    z_hat = np.concatenate([crpi.predict(np.column_stack([r[0], r[1]]), dt=dt)[0][:-1]
                            for r in rows])
    del x_all
    e = errors(z_all, z_hat)
    result = FitResult(model_=crpi, method="identify_crpi", cond=float(fits["rdpi"].cond),
                       n_samples=int(z_all.size), notes="CRPI on its coupling runs",
                       seconds=time.perf_counter() - t_start, **e)
    info["crpi"] = result.to_dict()
    if out is not None:
        _write(Path(out), fits, trained[net_spec.training], crpi, result, info,
               (u, z_u, F, z_f, rows, dt))
    return result


def _write(out: Path, fits, net_result, crpi, result, info, data) -> None:
    """The stage's :data:`FILES`, all or none: each goes to a temporary file of its own beside
    its destination (:func:`hystctl.safeio.atomic_open`) and they are renamed into place only
    when all are written, ``model.yaml`` last; a stop request waits for all of them. A full
    disk or a read-only folder is one message and leaves no temporary file and no half result
    (an earlier result stays as it was)."""
    from hystctl.files.modelfile import model_text
    from hystctl.interrupts import deferred
    from hystctl.rundir.folder import format_block, json_text
    from hystctl.safeio import atomic_write_all, io_errors

    def csv(columns, values) -> bytes:
        block = np.column_stack([np.asarray(v, dtype=float) for v in values])
        return (",".join(columns) + "\n").encode() + format_block(block)

    u, z_u, F, z_f, rows, dt = data
    runs = [np.column_stack([np.full(uu.size, i), np.arange(uu.size) * dt, uu, ff, both, au, af,
                             lam]) for i, (uu, ff, both, au, af, lam) in enumerate(rows)]
    coupling = np.vstack(runs) if runs else np.zeros((0, 8))
    texts = {
        "pi.yaml": model_text(fits["pi"].model_, fit=fits["pi"].to_dict()),
        "rdpi.yaml": model_text(fits["rdpi"].model_, fit=fits["rdpi"].to_dict()),
        "h2.yaml": model_text(fits["h2"].model_, fit=fits["h2"].to_dict()),
        "coupling.yaml": model_text(net_result.model_, fit=net_result.to_dict()),
        "fit.json": json_text({**result.to_dict(), "parts": info}),
        "data.csv": csv(("t", "u", "F", "y"), (np.arange(u.size) * dt, u, np.zeros_like(u), z_u)),
        "data_load.csv": csv(("t", "u", "F", "y"),
                             (np.arange(F.size) * dt, np.zeros_like(F), F, z_f)),
        "data_coupling.csv": csv(("run", "t", "u", "F", "y", "y_u", "y_F", "lambda"),
                                 coupling.T),
        "model.yaml": model_text(crpi, fit=result.to_dict()),
    }
    with io_errors(out, "create the folder"):
        out.mkdir(parents=True, exist_ok=True)
    with deferred():  # model.yaml renamed last; a stop request waits for all of them
        atomic_write_all(out, {name: texts[name] for name in FILES})


#: the ``identify_crpi`` stage (registry entry)
STAGE = CRPIStage()
