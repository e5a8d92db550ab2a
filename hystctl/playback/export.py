"""A feedforward experiment's command, exported as waveform files a rig plays.

``hystctl track SPEC --export csv --export arb`` runs the experiment on the twin as usual and
then writes, in every completed run's folder, the command the controller sent, at the rig's
sample rate and in its file format (:mod:`hystctl.playback.formats`), plus ``waveform.json`` saying
what was written. The rig (a signal generator, the vendor's software) plays it, a scope
records the response, and ``hystctl import`` aligns and scores it
(:mod:`hystctl.playback.response`).

Only a command that does not depend on the measured output can be played by a waveform
generator: an open-loop ``drive:``, or a controller without feedback (``none``,
``feedforward``: the two-level controllers without PI gains). A controller with feedback
(``pi``, ``combined``) or one that reads a measured signal (``crpi_ff``'s load cell) is
refused with the spec's ``file:line``; a user's own controller (``kind: python``) is probed,
its command computed twice with two different measured outputs, and refused when they
differ.

The command is recomputed from the run's ``meta.json`` (its resolved spec, seed and model)
through the same loop as the run, so it is the run's command to the last bit, and checked
against the run's ``data.csv`` (written with 9 decimals). A run with a pre-roll
(:class:`hystctl.spec.schema.PrerollSpec`) exports the pre-roll's command first: the rig must be
brought to the reference's first value as the twin was; ``waveform.json`` says how many points
that is.

The rig's rate is the run's sample rate ``1 / dt`` or a whole multiple of it
(``--export-rate``): each sample is then repeated (zero-order hold, what the twin's input
saw), so no interpolation changes the command.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from hystctl.errors import DataError, HystctlError, InputError, SpecError
from hystctl.spec import builders

__all__ = ["RunCommand", "run_command", "check_export", "export_run", "upsampling"]


@dataclass
class RunCommand:
    """The command of a completed run, recomputed from its folder.

    Attributes
    ----------
    folder : Path
        The run's folder.
    meta : dict
        Its ``meta.json``.
    spec : hystctl.spec.schema.ExperimentSpec
        Its resolved spec.
    plant, model, controller
        The parts rebuilt (``controller`` is None for a drive).
    t : ndarray, shape (n,)
        The run's sample times in s.
    r : ndarray or None
        The reference in the plant's output units (None for a drive).
    u : ndarray, shape (n,)
        The command in the plant's input units.
    pre : ndarray
        The pre-roll's command (empty without a pre-roll).
    how : str
        Why the command does not depend on the measured output.
    """

    folder: Path
    meta: dict
    spec: Any
    plant: Any
    model: Any
    controller: Any
    t: np.ndarray
    r: np.ndarray | None
    u: np.ndarray
    pre: np.ndarray
    how: str

    @property
    def dt(self) -> float:
        """The run's sample time in s."""
        return float(self.spec.dt)

    @property
    def unit(self) -> str:
        """The command's unit (the plant's first input)."""
        return self.plant.inputs[0].unit

    @property
    def waveform(self) -> np.ndarray:
        """Pre-roll and run, one sample per ``dt``."""
        return np.concatenate([self.pre, self.u])


def _feedback(ctrl_spec, cls) -> str | None:
    """Why a controller (kind and class) depends on the measured output, or None if it
    does not, or "probe" when only running it can tell."""
    from hystctl.controllers.two_level import TwoLevel

    needs = getattr(cls, "needs_outputs", ())
    if needs:
        return f"it reads the measured {', '.join(needs)}"
    if isinstance(cls, type) and issubclass(cls, TwoLevel):
        d = ctrl_spec.model_dump()
        if d.get("kp", 0.0) or d.get("ki", 0.0):
            return f"it has PI feedback (kp {d.get('kp', 0.0):g}, ki {d.get('ki', 0.0):g})"
        return None
    return "probe"


def check_export(spec_path: str | Path, formats, rate: float | None, gain: float) -> None:
    """The checks of ``track --export`` that need no run (exit 2 before anything runs).

    Raises
    ------
    SpecError
        A run whose controller has feedback or reads a measured signal, or a plant that plays
        a recording.
    InputError
        A format, rate or gain that cannot be used.
    """
    from hystctl.playback.formats import FORMATS
    from hystctl.spec.load import load_spec

    bad = [f for f in formats if f not in FORMATS]
    if bad:
        raise InputError(f"--export: unknown format {bad[0]!r}; valid: {', '.join(FORMATS)}")
    if not (math.isfinite(gain) and gain > 0):
        raise InputError(f"--amplifier-gain: must be > 0 (plant input units per generator "
                         f"volt), got {gain!r}")
    loaded = load_spec(spec_path)
    for run in loaded.runs:
        s = run.spec
        _check_points(run, upsampling(rate, s.dt), rate, formats)
        where = loaded.where("controller", "kind")
        if getattr(builders.plant_class(s.plant, search=run.folder), "open_loop", False):
            raise SpecError(f"{loaded.where('plant', 'kind')}: plant: --export: plant "
                            f"{s.plant.kind} plays a recording; it has no command to export")
        if s.controller is None:
            continue
        cls = builders.controller_class(s.controller, where=where, search=run.folder)
        why = _feedback(s.controller, cls)
        if why not in (None, "probe"):
            raise SpecError(
                f"{where}: controller: --export: {run.controller} [run {run.run_id}] depends "
                f"on the measured output ({why}); a waveform generator plays a fixed command, "
                "so export a feedforward experiment (controller: none or feedforward, or a "
                "drive:)")
        if len(getattr(cls, "commands", ("u",))) != 1:
            raise SpecError(f"{where}: controller: --export: {run.controller} commands "
                            f"{', '.join(cls.commands)}; a waveform file holds one channel")


def _check_points(run, m: int, rate: float | None, formats) -> None:
    """Refuse a waveform longer than the sample limit (or than an .arb file holds) before the
    run, from its numbers alone: the run's and its pre-roll's samples, ``m`` points each."""
    from hystctl.playback.formats import ARB_MAX_POINTS
    from hystctl.resources import limit, size_runs

    s = run.spec
    seconds = s.run_duration + (s.preroll.ramp + s.preroll.hold if s.preroll else 0.0)
    points = size_runs(seconds, s.dt).samples_per_run * m
    cap = limit("samples", error=InputError)
    at = f"{rate:g} Hz" if rate is not None else "the run's rate"
    if points > cap:
        raise InputError(
            f"--export-rate: run {run.run_id} at {at} is a waveform of {points:.4g} points, "
            f"beyond the limit of {cap:,.0f} points (HYSTCTL_MAX_SAMPLES); give a lower "
            "--export-rate or a shorter run")
    if "arb" in formats and points > ARB_MAX_POINTS:
        raise InputError(
            f"--export-rate: run {run.run_id} at {at} is {points:.4g} points; a 33500B/33600A "
            f"waveform holds at most {ARB_MAX_POINTS:,} (16 M with the memory option); give a "
            "lower --export-rate or a shorter run")


def upsampling(rate: float | None, dt: float) -> int:
    """Points per run sample at the rig's ``rate`` [Hz] (``None``: the run's own, 1).

    Raises
    ------
    InputError
        ``rate`` is not a whole multiple of ``1 / dt``.
    """
    if rate is None:
        return 1
    if not (math.isfinite(rate) and rate > 0):
        raise InputError(f"--export-rate: must be a sample rate > 0 Hz, got {rate!r}")
    m = rate * dt
    k = round(m)
    if k < 1 or abs(m - k) > 1e-9 * max(k, 1):
        raise InputError(
            f"--export-rate: {rate:g} Hz is not a whole multiple of the run's sample rate "
            f"{1.0 / dt:g} Hz (dt = {dt:g} s); each run sample is held for a whole number of "
            "points. Use a multiple, or set the spec's dt to the rig's sample time")
    return int(k)


def _probe(controller, r, limits) -> tuple[np.ndarray, float]:
    """Commands of a controller stepped in plain Python with two different measured outputs
    (``y = r`` and ``y = the reference's mean``): the command and their largest difference."""
    out = []
    for y in (r, np.full(r.size, float(np.mean(r)))):
        state, u = controller.initial_state(), np.empty(r.size)
        for k in range(r.size):
            c, state = controller.step(float(r[k]), float(y[k]), state)
            u[k] = float(np.asarray(c).ravel()[0])
        out.append(u)
    lo, hi = limits
    a, b = (np.clip(c, lo, hi) for c in out)
    return a, float(np.max(np.abs(a - b)))


def run_command(folder: str | Path) -> RunCommand:
    """The command of a completed run (module docstring), checked against its data.csv.

    Raises
    ------
    DataError
        The folder is not a completed run, or its data.csv disagrees with the command.
    SpecError
        Its controller depends on the measured output, or its plant plays a recording.
    """
    from hystctl.files.yamlio import YamlDoc
    from hystctl.loop import simulate
    from hystctl.rundir.folder import read_data_csv, read_meta
    from hystctl.spec.schema import ExperimentSpec

    folder = Path(folder)
    meta = read_meta(folder)
    if meta.get("status") != "COMPLETED":
        raise DataError(f"{folder}: run {meta.get('run')} is {meta.get('status')}, not "
                        "COMPLETED; only a completed run has a command to play")
    try:
        spec = ExperimentSpec.model_validate(meta["spec"])
    except Exception as exc:  # noqa: BLE001 - a meta.json from another version
        raise DataError(f"{folder / 'meta.json'}: its spec is not valid for this hystctl: "
                        f"{exc}") from None
    source = meta.get("source") or ""
    search = Path(source).resolve().parent if source else None
    from hystctl.spec import recordings as spec_recordings

    spec_recordings.resolve(spec, YamlDoc(meta["spec"], source or str(folder), {}))
    plant = builders.build_plant(spec.plant, limits=spec.limits, search=search)
    if getattr(plant, "open_loop", False):
        raise SpecError(f"{folder}: plant {plant.kind} plays a recording; it has no command "
                        "to export")
    t, v = builders.build_signal(spec.signal, spec.run_duration, spec.dt)
    model = controller = None
    pre = np.zeros(0)
    r = None
    if spec.drive is not None:
        u = builders.to_plant_units(plant, v, spec.drive.units, use="drive")
        how = "an open-loop drive"
    else:
        from hystctl.engine.preroll import preroll_reference
        from hystctl.files.modelfile import model_from_dict

        units = spec.reference.units or ("normalized" if plant.normalization else None)
        r = builders.to_plant_units(plant, v, units)
        if meta.get("model"):
            model = model_from_dict(meta["model"], source=f"{folder / 'meta.json'} model")
        limits = builders.plant_limits(plant)
        controller = builders.build_controller(spec.controller, model=model, plant=plant,
                                               dt=spec.dt, limits=limits, search=search)
        cls = type(controller)
        why = _feedback(spec.controller, cls)
        if why not in (None, "probe"):
            raise SpecError(f"{folder}: controller {meta.get('controller', {}).get('kind')} "
                            f"depends on the measured output ({why}); a waveform generator "
                            "plays a fixed command")
        if len(controller.commands) != 1:
            raise SpecError(f"{folder}: the controller commands {', '.join(controller.commands)}"
                            "; a waveform file holds one channel")
        if spec.preroll is not None:
            pre_r = preroll_reference(plant, r, spec.dt, ramp=spec.preroll.ramp,
                                      hold=spec.preroll.hold, join=spec.preroll.join)
        else:
            pre_r = np.zeros(0)
        r_all = np.concatenate([pre_r, r])
        if why is None:
            # no feedback: the loop's own commands (compiled, as the run), any measured output
            res, _ = simulate(plant, controller, r_all, spec.dt, seed=int(meta["seed"]))
            command = np.array(res.inputs[controller.commands[0]])
            how = "a controller without feedback"
        else:
            command, diff = _probe(controller, r_all, limits)
            scale = max(float(np.ptp(command)), 1e-12)
            if diff > 1e-9 * scale:
                raise SpecError(
                    f"{folder}: controller {type(controller).__name__}: its command changes "
                    f"with the measured output (by up to {diff:.3g} {plant.inputs[0].unit}); "
                    "a waveform generator plays a fixed command")
            how = "a controller whose command does not change with the measured output (probed)"
        pre, u = command[:pre_r.size], command[pre_r.size:]
    data = read_data_csv(folder / "data.csv")
    name = plant.input_names[0]
    if name not in data.columns or data.rows != u.size:
        raise DataError(f"{folder / 'data.csv'}: expected {u.size} rows with a column {name!r}"
                        f", found {data.rows} rows and columns {', '.join(data.columns)}")
    diff = float(np.max(np.abs(data.column(name) - u)))
    if diff > 1e-8 * max(1.0, float(np.max(np.abs(u)))):
        raise DataError(f"{folder / 'data.csv'}: its {name} differs from the command recomputed "
                        f"from meta.json by up to {diff:.3g}; was the run made by another "
                        "version of hystctl?")
    return RunCommand(folder=folder, meta=meta, spec=spec, plant=plant, model=model,
                      controller=controller, t=t, r=r, u=np.asarray(u, dtype=float),
                      pre=np.asarray(pre, dtype=float), how=how)


def export_run(folder: str | Path, formats, *, rate: float | None = None,
               gain: float = 1.0) -> dict[str, Any]:
    """Write a completed run's command as waveform files in its folder (module docstring).

    Parameters
    ----------
    folder : str or Path
        The run's folder (``DIR/<run-id>`` of ``hystctl track``).
    formats : sequence of str
        Of :data:`hystctl.playback.formats.FORMATS`: ``csv``, ``twocol``, ``arb``.
    rate : float, optional
        The rig's sample rate in Hz, a whole multiple of the run's (default: the run's).
    gain : float
        The amplifier's gain: plant input units per generator volt (``twocol``, ``arb``).

    Returns
    -------
    dict
        What ``waveform.json`` holds (files, rate, points, pre-roll, levels).

    Raises
    ------
    InputError, DataError, SpecError
        Nothing is written then.
    """
    from hystctl.playback import formats as rigfiles
    from hystctl.rundir.folder import write_json_atomic

    cmd = run_command(folder)
    m = upsampling(rate, cmd.dt)
    fs = m / cmd.dt
    w = np.repeat(cmd.waveform, m)
    volts = w / float(gain)
    if "arb" in formats:  # its limits first: nothing is written when it cannot be
        try:
            rigfiles.check_arb(w, gain)
        except HystctlError as exc:
            raise InputError(f"{Path(folder)}: {exc.message}") from None
    files: dict[str, str] = {}
    info: dict[str, Any] = {}
    for fmt in dict.fromkeys(formats):
        path = Path(folder) / rigfiles.FILE_NAMES[fmt]
        if fmt == "csv":
            rigfiles.write_csv(path, w, fs)
        elif fmt == "twocol":
            rigfiles.write_twocol(path, w, fs, gain)
        else:
            a = rigfiles.write_arb(path, w, fs, gain)
            info["arb"] = {"high_level_v": a.high, "low_level_v": a.low,
                           "quantization_v": a.quantization,
                           "note": "33500B/33600A: arb filter STEP or OFF, burst of 1 cycle"
                                   + ("; more than 1 M points needs the memory option"
                                      if a.points > 1_000_000 else "")}
        files[fmt] = path.name
    doc = {
        "run": cmd.meta.get("run"), "experiment": cmd.meta.get("experiment"),
        "command": cmd.how, "unit": cmd.unit, "rate_hz": fs, "dt_s": cmd.dt,
        "points_per_sample": m, "points": int(w.size), "duration_s": w.size / fs,
        "preroll_samples": int(cmd.pre.size), "preroll_points": int(cmd.pre.size * m),
        "amplifier_gain": float(gain),
        "generator_volts": [float(volts.min()), float(volts.max())],
        "files": files, **info,
    }
    write_json_atomic(Path(folder) / "waveform.json", doc)
    return doc
