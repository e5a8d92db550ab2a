"""The device side of a rig that runs the generated controller (``hystctl codegen``) itself.

On a rig in device-side control, the firmware is built with the generated ``NAME.c`` and
closes the loop on its own timer: per sample it reads ``y(k)``, calls ``NAME_step`` (the
limits, slew rate and safe value are inside it) and applies ``u(k)``; the host only sends
references and reads what happened. :class:`DeviceKernel` is that loop for a simulated plant:
the plant's compiled ``output`` and ``update`` (the simulations' own kernels, as
:mod:`hystctl.rig.emulator_template` steps them) around the *very C* the device runs, loaded
from the generated shared library (:class:`hystctl.codegen.Library`) and called from the
compiled loop through its C function pointer (numba calls a ctypes function without Python in
between). A block of ``n`` samples is one call.

The kernel is compiled once per (plant steps, library) in a process (about a second; a loop
calling a C function is not cached on disk: the function's address changes per process).
"""

from __future__ import annotations

import ctypes

import numpy as np

from hystctl.errors import InputError

__all__ = ["DeviceKernel", "DeviceBlock"]

_KERNELS: dict = {}


def _kernel(step, plant_output, plant_update):
    from numba import njit

    @njit
    def run(ref, noise, exo, cmd_to_in, lo, hi, ps, pp, st, yb, cb, ys, us, status):
        n = ref.shape[0]
        n_out = ys.shape[1]
        n_in = us.shape[1]
        y = np.zeros(n_out)
        u = np.zeros(n_in)
        bad = 0
        for k in range(n):
            plant_output(ps, pp, noise, k, y)
            for i in range(n_out):
                yb[i] = y[i]  # in the library's precision, as the device's ADC reading
            status[k] = step(st.ctypes.data, ref[k].ctypes.data, yb.ctypes.data,
                             cb.ctypes.data)
            bad += status[k] != 0
            for i in range(n_in):
                u[i] = exo[k, i]
            for j in range(cmd_to_in.shape[0]):
                u[cmd_to_in[j]] = cb[j]
            for i in range(n_in):
                # the amplifier's own range (the generated step is inside it already)
                if not u[i] >= lo[i]:
                    u[i] = lo[i]
                elif u[i] > hi[i]:
                    u[i] = hi[i]
            plant_update(u, ps, pp)
            for i in range(n_out):
                ys[k, i] = y[i]
            for i in range(n_in):
                us[k, i] = u[i]
        return bad

    return run


class DeviceKernel:
    """A simulated plant closed by a generated controller's C step (module docstring).

    Parameters
    ----------
    plant : Plant
        A simulated plant with compiled steps.
    library : hystctl.codegen.Library
        The generated controller, compiled (its commands must be plant inputs).
    dt : float
        Sample time [s] (the plant's discretization).
    """

    def __init__(self, plant, library, dt: float) -> None:
        info = library.info
        names = list(plant.input_names)
        missing = [c for c in info["commands"] if c not in names]
        if missing or list(info["outputs"]) != list(plant.output_names):
            raise InputError(f"device: the generated controller commands {info['commands']} "
                             f"and reads {info['outputs']}; plant {plant.kind} has inputs "
                             f"{names} and outputs {list(plant.output_names)}")
        self.plant = plant
        self.library = library
        self.dt = float(dt)
        self.cp = plant.compiled(self.dt)
        self.cmd_to_in = np.array([names.index(c) for c in info["commands"]], dtype=np.int64)
        lim = plant.input_limits
        self.lo = np.array([lim[n][0] for n in names], dtype=float)
        self.hi = np.array([lim[n][1] for n in names], dtype=float)
        fn = getattr(library._lib, f"{library.name}_step")
        step = ctypes.CFUNCTYPE(ctypes.c_int, ctypes.c_void_p, ctypes.c_void_p,
                                ctypes.c_void_p, ctypes.c_void_p)(
            ctypes.cast(fn, ctypes.c_void_p).value)
        self._step = step  # keep the function object alive
        key = (self.cp.output, self.cp.update, ctypes.cast(fn, ctypes.c_void_p).value)
        if key not in _KERNELS:
            _KERNELS[key] = _kernel(step, self.cp.output, self.cp.update)
        self._run = _KERNELS[key]
        self.dtype = library.dtype
        self.state = np.zeros(ctypes.sizeof(library._state), dtype=np.uint8)  # NAME_state
        self.reset()

    def reset(self) -> None:
        """The plant at rest, the controller at ``NAME_init``."""
        self.ps = np.asarray(self.plant.initial_state(), dtype=float).copy()
        self.library._init(self.state.ctypes.data)

    def run(self, ref, noise, exo=None):
        """One block: the references handed to the controller, the sensor noise of its samples.

        Parameters
        ----------
        ref : ndarray, shape (n, n_ref)
            ``r(k + preview)`` per sample, in the plant's output units.
        noise : ndarray, shape (n, n_noise)
            Standard-normal sensor noise (:func:`hystctl.noise.noise_matrix`).
        exo : ndarray, shape (n, n_in), optional
            The inputs the controller does not command (default: the plant's rest input).

        Returns
        -------
        y, u : ndarray, shapes (n, n_out), (n, n_in)
            ``y(k)`` measured before ``u(k)`` acts, and ``u(k)`` applied.
        status : ndarray of int, shape (n,)
            ``NAME_step``'s return per sample (0: OK).
        """
        lib = self.library
        ref = np.ascontiguousarray(np.reshape(ref, (-1, lib.n_ref)), dtype=self.dtype)
        n = ref.shape[0]
        if exo is None:
            exo = np.tile(np.asarray(self.plant.rest_input(), dtype=float), (n, 1))
        exo = np.ascontiguousarray(exo, dtype=float)
        ys = np.empty((n, lib.n_out))
        us = np.empty((n, len(self.lo)))
        status = np.zeros(n, dtype=np.int32)
        yb = np.zeros(lib.n_out, dtype=self.dtype)
        cb = np.zeros(lib.n_cmd, dtype=self.dtype)
        self._run(ref, np.ascontiguousarray(noise, dtype=float), exo, self.cmd_to_in, self.lo,
                  self.hi, self.ps, self.cp.params, self.state, yb, cb, ys, us, status)
        return ys, us, status


class DeviceBlock:
    """The device's loop by blocks, as ``hystctl emulate`` runs it in device-side control.

    The same loop as :class:`DeviceKernel` (the plant's compiled steps around the generated
    C step), with the device's clock per sample (its lateness, overruns) and the values of a
    D frame as output, from :mod:`hystctl.rig.device_template`: compiled per plant and
    cached on disk (the step's address is an argument, :mod:`hystctl.rig.ccall`).

    Parameters
    ----------
    plant : Plant
        A simulated plant with compiled steps.
    library : hystctl.codegen.Library
        The generated controller (its commands must be plant inputs, its outputs the plant's).
    dt : float
        Sample time [s].
    """

    def __init__(self, plant, library, dt: float) -> None:
        from hystctl.loop.compiled import specialise
        from hystctl.rig import ccall, device_template

        info = library.info
        names = list(plant.input_names)
        missing = [c for c in info["commands"] if c not in names]
        if missing or list(info["outputs"]) != list(plant.output_names):
            raise InputError(f"device: the generated controller commands {info['commands']} "
                             f"and reads {info['outputs']}; plant {plant.kind} has inputs "
                             f"{names} and outputs {list(plant.output_names)}")
        self.plant = plant
        self.library = library
        self.dt = float(dt)
        self.dt_ns = int(round(self.dt * 1e9))
        self.cp = plant.compiled(self.dt)
        self.mod = specialise(device_template, plant_output=self.cp.output,
                              plant_update=self.cp.update)
        self.step_fn = ccall.step_address(library)
        self.clock_fn = ccall.clock_address()
        self.cmd_to_in = np.array([names.index(c) for c in info["commands"]], dtype=np.int64)
        lim = plant.input_limits
        self.lo = np.array([lim[n][0] for n in names], dtype=float)
        self.hi = np.array([lim[n][1] for n in names], dtype=float)
        self.exo = np.asarray(plant.rest_input(), dtype=float).copy()
        self.n_in, self.n_out, self.n_ref = len(names), len(plant.output_names), library.n_ref
        self.width = self.n_out + self.n_in + 2
        dtype = library.dtype
        self.rb = np.zeros(max(self.n_ref, 1), dtype=dtype)[:self.n_ref]
        self.yb = np.zeros(self.n_out, dtype=dtype)
        self.cb = np.zeros(library.n_cmd, dtype=dtype)
        self.u = self.exo.copy()
        self.y = np.zeros(self.n_out)
        self.ts = np.zeros(2, dtype=np.int64)
        self.state = np.zeros(ctypes.sizeof(library._state), dtype=np.uint8)  # NAME_state
        self.reset()

    def reset(self) -> None:
        """The plant at rest, the controller at ``NAME_init``, the inputs at rest."""
        self.ps = np.asarray(self.plant.initial_state(), dtype=float).copy()
        self.library._init(self.state.ctypes.data)
        self.u[:] = self.exo

    def measure(self, noise, row: int) -> np.ndarray:
        """``y`` now, with the noise of ``noise[row]`` (the hello's ``y(0)``)."""
        self.mod.measure(self.ps, self.cp.params, noise, row, self.y)
        return self.y.copy()

    def safe(self) -> np.ndarray:
        """``NAME_safe``: the commands at their safe values (applied to :attr:`u`)."""
        fn = getattr(self.library._lib, f"{self.library.name}_safe")
        fn.argtypes = [ctypes.c_void_p, ctypes.c_void_p]
        fn(self.state.ctypes.data, self.cb.ctypes.data)
        self.u[self.cmd_to_in] = self.cb
        return self.u.copy()

    def run(self, ref, r0: int, n: int, noise, row0: int, t0_ns: int, k0: int,
            out: np.ndarray) -> tuple[int, int]:
        """Samples ``k0 .. k0 + n - 1`` (:func:`hystctl.rig.device_template.block`)."""
        done, status = self.mod.block(
            self.step_fn, self.clock_fn, self.state, ref, r0, n, noise, row0, self.exo,
            self.cmd_to_in, self.lo, self.hi, self.ps, self.cp.params, self.rb, self.yb,
            self.cb, self.u, self.y, np.int64(t0_ns), k0, self.dt_ns, self.ts, out)
        return int(done), int(status)
