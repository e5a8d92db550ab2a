"""Rig commands: ``emulate`` (a simulated plant behind the rig protocol, on loopback)."""

from __future__ import annotations

from enum import StrEnum
from pathlib import Path
from typing import Annotated

import typer

from hystctl.cli.app import app, guard_output, handle_errors, print_error
from hystctl.errors import InputError

__all__ = ["emulate"]

class HelloFault(StrEnum):
    """How ``--bad-hello`` spoils the answer to the hello."""

    crc = "crc"
    seq = "seq"
    garbage = "garbage"


def _plant_spec(source: Path | None, kind: str | None, params: list[str]):
    """The plant to serve: a spec's (or a plant file's) ``plant:``, or a kind; ``--param``
    values override (YAML scalars: ``--param noise_std=0``)."""
    import yaml

    from hystctl.files.yamlio import load_yaml, validate
    from hystctl.spec.schema import PlantSpec

    if source is not None:
        doc = load_yaml(source, error=InputError)
        data = doc.data
        if isinstance(data, dict) and "plant" in data:
            path: tuple = ("plant",)
            data = data["plant"]
        else:
            path = ()
        if kind is not None:
            raise InputError("emulate: give a spec (or plant file) or --plant KIND, not both")
        from hystctl.files.yamlio import YamlDoc

        sub = YamlDoc(data, doc.source, {k[len(path):]: v for k, v in doc.lines.items()
                                         if k[:len(path)] == path})
        spec = validate(PlantSpec, sub, error=InputError)
    elif kind is not None:
        spec = PlantSpec(kind=kind)
    else:
        from hystctl.plants import PLANTS
        simulated = [k for k in PLANTS.kinds() if k not in PLANTS.kinds("hardware")]
        raise InputError("emulate: give a spec (its plant: is served), a plant file, or "
                         f"--plant KIND ({', '.join(simulated)})")
    extra = {}
    for item in params:
        name, sep, value = item.partition("=")
        if not sep or not name.strip():
            raise InputError(f"--param {item!r}: expected NAME=VALUE")
        try:
            extra[name.strip()] = yaml.safe_load(value)
        except yaml.YAMLError as exc:
            raise InputError(f"--param {item!r}: the value is not a YAML scalar: {exc}") from None
    if extra:
        spec = spec.model_copy(update={"params": {**spec.params, **extra}})
    return spec, (source.resolve().parent if source is not None else None)


def _controller_library(manifest: Path):
    """The generated controller of ``--controller NAME.json``, compiled (device-side
    control)."""
    import json

    from hystctl import codegen

    try:
        info = json.loads(manifest.read_text(encoding="utf-8"))
        name = info["name"]
    except (OSError, ValueError, KeyError, TypeError):
        raise InputError(f"--controller {manifest}: not the NAME.json of `hystctl codegen` "
                         "(it names the generated files)") from None
    if not (manifest.parent / f"{name}.c").is_file():
        raise InputError(f"--controller {manifest}: {name}.c is not beside it (the files "
                         "`hystctl codegen` wrote)")
    if codegen.find_compiler() is None:
        raise InputError("--controller: no C compiler found (cc, gcc, clang or $CC): the "
                         "generated controller cannot be built")
    return codegen.Library(codegen.compile_library(manifest.parent, name), manifest)


@app.command()
@handle_errors
def emulate(
    source: Annotated[
        Path | None,
        typer.Argument(help="An experiment spec (its `plant:` is served) or a plant file "
                       "(`kind:`, `params:`).", exists=True, dir_okay=False, show_default=False),
    ] = None,
    plant: Annotated[str | None, typer.Option("--plant", help="A plant kind to serve with its "
                                              "defaults (instead of a file).")] = None,
    param: Annotated[list[str] | None, typer.Option(
        "--param", help="NAME=VALUE: a plant parameter (repeatable).")] = None,
    port: Annotated[int, typer.Option(min=0, max=65535, help="TCP port on 127.0.0.1 (0: a "
                                      "free one, printed).")] = 0,
    seed: Annotated[int | None, typer.Option(min=0, help="Sensor-noise seed (default: the "
                                             "run's, from the host's hello).")] = None,
    record: Annotated[Path | None, typer.Option(help="Write every frame received to this "
                                                "new CSV (session, frame, kind, seq, values); "
                                                "an existing one only with --force (appended "
                                                "to).", dir_okay=False)] = None,
    force: Annotated[bool, typer.Option("--force", help="Append to an existing --record file "
                                        "(never the served spec or plant file).")] = False,
    sessions: Annotated[int | None, typer.Option(min=1, help="Exit after this many "
                                                 "connections.")] = None,
    watchdog_ms: Annotated[float | None, typer.Option(min=0.1, help="Device-side watchdog: "
                                                      "safe values when commands stop for "
                                                      "this long.")] = None,
    safe: Annotated[list[str] | None, typer.Option(
        help="NAME=VALUE: the emulator's own safe value of an input (default: the plant's "
        "rest).")] = None,
    drop: Annotated[list[int] | None, typer.Option(
        min=0, help="Do not answer this command frame (repeatable).")] = None,
    late: Annotated[list[int] | None, typer.Option(
        min=0, help="Answer this frame --late-ms late (repeatable).")] = None,
    late_ms: Annotated[float, typer.Option(min=0, help="Delay of a --late reply.")] = 20.0,
    garbage: Annotated[list[int] | None, typer.Option(
        min=0, help="Send garbage bytes before this frame's answer (repeatable).")] = None,
    bad_crc: Annotated[list[int] | None, typer.Option(
        min=0, help="Answer this frame with a bad checksum (repeatable).")] = None,
    bad_seq: Annotated[list[int] | None, typer.Option(
        min=0, help="Answer this frame with a wrong sequence number (repeatable).")] = None,
    stall: Annotated[int | None, typer.Option(min=0, help="From this frame on answer nothing "
                                              "(the connection stays open).")] = None,
    close: Annotated[int | None, typer.Option(min=0, help="Close the connection at this "
                                              "frame.")] = None,
    stuck: Annotated[int | None, typer.Option(min=0, help="From this frame on the sensor "
                                              "repeats its reading.")] = None,
    out_of_range: Annotated[int | None, typer.Option(min=0, help="From this frame on the first "
                                                     "output reads --out-of-range-value.")] = None,
    out_of_range_value: Annotated[float, typer.Option(help="The out-of-range reading.")] = 1e6,
    silent: Annotated[bool, typer.Option(help="Never answer (a device that is not there).")
                      ] = False,
    bad_hello: Annotated[HelloFault | None, typer.Option(
        help="Answer the hello with a bad checksum, a wrong sequence number or garbage.")
    ] = None,
    realtime_priority: Annotated[int | None, typer.Option(
        min=1, max=99, help="Serve under SCHED_FIFO at this priority (needs CAP_SYS_NICE).")
    ] = None,
    cpu: Annotated[int | None, typer.Option(min=0, help="Serve on this CPU (the host's paced "
                                            "loop on the same one answers fastest).")] = None,
    controller: Annotated[Path | None, typer.Option(
        "--controller", help="Serve device-side control with this generated controller: the "
        "NAME.json of `hystctl codegen` (its NAME.c is compiled with cc beside it); the "
        "emulator runs the very C a device's firmware is built with.", exists=True,
        dir_okay=False)] = None,
    protocol: Annotated[int, typer.Option(min=1, max=2, help="The highest protocol version "
                                          "spoken (1: a device whose firmware predates "
                                          "device-side control).")] = 2,
    starve: Annotated[int | None, typer.Option(min=0, help="Device-side control: lose the "
                                               "reference frames from this one on (an "
                                               "underrun).")] = None,
) -> None:
    """Serve a simulated plant over loopback TCP with the rig protocol, in real time.

    Listens on 127.0.0.1 only and prints its URL (`socket://127.0.0.1:PORT`) for a rig's
    `url:`. Each host's hello starts the plant at rest; every command frame advances it by
    one sample per command through the plant's compiled steps (the simulations' own kernels).
    Faults are injected by command-frame index within each connection (0-based): `--drop`,
    `--late` (by `--late-ms`), `--garbage`, `--bad-crc`, `--bad-seq` (repeatable), `--stall`,
    `--close`, `--stuck`, `--out-of-range`, `--silent`, `--bad-hello`. With `--controller`
    (a generated NAME.json) it also serves device-side control: the generated C step closes
    the loop on the emulator's clock, block by block (docs/rig_protocol.md); `--starve` loses
    its reference frames, `--stall` and `--close` count its data frames. Ctrl-C or SIGTERM
    stops it.
    """
    import signal

    from hystctl.rig.emulator import Emulator, Faults
    from hystctl.spec import builders

    if record is not None:  # checked before anything is built: never an input, never lost
        record = guard_output(record, inputs={"SOURCE": source} if source else None,
                              force=force, option="--record")
    spec, search = _plant_spec(source, plant, list(param or []))
    where = str(source) if source is not None else "--plant"
    the_plant = builders.build_plant(spec, where=where, search=search)
    safe_values = None
    if safe:
        safe_values = the_plant.rest_input().astype(float)
        for item in safe:
            name, sep, value = item.partition("=")
            if not sep or name not in the_plant.input_names:
                raise InputError(f"--safe {item!r}: expected NAME=VALUE with NAME one of "
                                 f"{', '.join(the_plant.input_names)}")
            try:
                safe_values[the_plant.input_names.index(name)] = float(value)
            except ValueError:
                raise InputError(f"--safe {item!r}: {value!r} is not a number") from None
    faults = Faults(drop=set(drop or ()), late=set(late or ()), late_ms=late_ms,
                    garbage=set(garbage or ()), bad_crc=set(bad_crc or ()),
                    bad_seq=set(bad_seq or ()), stall=stall, close=close, stuck=stuck,
                    out_of_range=out_of_range, out_of_range_value=out_of_range_value,
                    silent=silent, bad_hello=None if bad_hello is None else bad_hello.value,
                    starve=starve)
    library = _controller_library(controller) if controller is not None else None
    emu = Emulator(the_plant, port=port, faults=faults, seed=seed, safe=safe_values,
                   watchdog_s=None if watchdog_ms is None else watchdog_ms / 1e3, record=record,
                   library=library, protocol=protocol)
    sched = emu.realtime(realtime_priority, cpu)
    emu.warm_up()
    ins = ", ".join(f"{s.name} [{s.unit}]" for s in the_plant.inputs)
    outs = ", ".join(f"{s.name} [{s.unit}]" for s in the_plant.outputs)
    mode = "paced" + (f" and device-side control ({library.info['controller']}, "
                      f"{library.info['precision']}, id {library.info.get('id', 0):06x})"
                      if library is not None else "") + f", protocol {protocol}"
    typer.echo(f"hystctl emulate: {the_plant.kind} (inputs {ins}; outputs {outs}); {mode}; "
               f"faults: {faults.describe()}; {sched}")
    typer.echo(f"listening on {emu.url}")

    def _stop(signum, frame) -> None:
        emu.stop()

    old = {s: signal.signal(s, _stop) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        served = emu.serve(sessions, on_event=typer.echo)
    finally:
        for s, h in old.items():
            signal.signal(s, h)
        emu.close()
    if sessions is None or served < sessions:
        print_error(f"emulate: stopped after {served} connection(s)")
