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

from hystctl import builders
from hystctl.errors import HystctlError, SpecError
from hystctl.registry import SIGNALS

__all__ = ["CRPIStageSpec", "identify_crpi", "check_crpi_stage", "coupling_data", "STAGE_KIND"]

#: the ``model.kind`` of this stage
STAGE_KIND = "identify_crpi"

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


def derive_seed(seed: int, *key: int) -> int:
    """The seeds of the stage's runs: :func:`hystctl.spec.derive_seed`'s rule (spawn keys)."""
    ss = np.random.SeedSequence(int(seed), spawn_key=tuple(int(k) for k in key))
    return int(ss.generate_state(1, dtype=np.uint32)[0])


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
                                        max_iter=it, output=lam_sig)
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
    from hystctl.modelfile import save_model
    from hystctl.runs import DataWriter, write_json_atomic

    out.mkdir(parents=True, exist_ok=True)
    save_model(crpi, out / "model.yaml", fit=result.to_dict())
    save_model(fits["pi"].model_, out / "pi.yaml", fit=fits["pi"].to_dict())
    save_model(fits["rdpi"].model_, out / "rdpi.yaml", fit=fits["rdpi"].to_dict())
    save_model(fits["h2"].model_, out / "h2.yaml", fit=fits["h2"].to_dict())
    save_model(net_result.model_, out / "coupling.yaml", fit=net_result.to_dict())
    write_json_atomic(out / "fit.json", {**result.to_dict(), "parts": info})
    u, z_u, F, z_f, rows, dt = data
    t = np.arange(u.size) * dt
    with DataWriter(out / "data.csv", ("t", "u", "F", "y")) as w:
        w.append({"t": t, "u": u, "F": np.zeros_like(u), "y": z_u})
    with DataWriter(out / "data_load.csv", ("t", "u", "F", "y")) as w:
        w.append({"t": np.arange(F.size) * dt, "u": np.zeros_like(F), "F": F, "y": z_f})
    with DataWriter(out / "data_coupling.csv",
                    ("run", "t", "u", "F", "y", "y_u", "y_F", "lambda")) as w:
        for i, (uu, ff, both, au, af, lam) in enumerate(rows):
            w.append({"run": np.full(uu.size, i), "t": np.arange(uu.size) * dt, "u": uu,
                      "F": ff, "y": both, "y_u": au, "y_F": af, "lambda": lam})
