"""Real rigs that stream: frames, link, paced loop, device-side control, emulator.

``docs/rig_protocol.md`` is the protocol and the reference firmware; a rig is the plant kind
``rig`` (:class:`hystctl.plants.rig.RigPlant`). The modules, one concept each:

=========================================  ====================================================
:mod:`hystctl.rig.frames`                  the frame layout, CRC, encode/decode (compiled and
                                           plain Python)
:mod:`hystctl.rig.link`                    the byte stream: pyserial's ``serial_for_url``
                                           (a port or ``socket://``), deadline-bounded reads
:mod:`hystctl.rig.portlock`                one run per port (a lock naming its holder)
:mod:`hystctl.rig.kernels`                 the compiled per-cycle work: commands (the
                                           simulations' slew-and-clip), reply checks, timing
:mod:`hystctl.rig.host_template`           the command kernel around a compiled controller
                                           step (a template, specialised per controller)
:mod:`hystctl.rig.recorder`                rows off the loop: a preallocated ring and a
                                           writer thread
:mod:`hystctl.rig.paced`                   the paced loop: absolute deadlines, hello, safe
                                           values, watchdog, stop requests, statistics
:mod:`hystctl.rig.faults`                  the errors (exit 2) and run faults (exit 1), in
                                           words
:mod:`hystctl.rig.session`                 a spec run on its rig: the spec's rig checks,
                                           the preflight, the engine's scheduler
:mod:`hystctl.rig.emulator`                ``hystctl emulate``: a simulated plant behind the
                                           protocol, with fault injection
:mod:`hystctl.rig.emulator_template`       the emulator's per-frame kernel around a compiled
                                           plant (a template)
:mod:`hystctl.rig.device_loop`             device-side control, the host's side: references
                                           out in blocks, the device's data blocks recorded
:mod:`hystctl.rig.device`                  the device's loop for a simulated plant around
                                           the generated C step (whole runs, and by blocks)
:mod:`hystctl.rig.device_template`         its compiled block loop with the device's clock
                                           (a template, specialised per plant)
:mod:`hystctl.rig.ccall`                   calling a C function by its address from a
                                           cached compiled loop
:mod:`hystctl.rig.emulator_device`         device-side control in ``hystctl emulate``: the
                                           session, its clock, underruns
=========================================  ====================================================

Nothing here is imported by ``hystctl --help``, and pyserial only by :mod:`hystctl.rig.link`.
"""

__all__ = ["frames", "link", "portlock", "kernels", "host_template", "recorder", "paced",
           "faults", "checks", "session", "emulator", "emulator_template", "device_loop",
           "device", "device_template", "ccall", "emulator_device"]
