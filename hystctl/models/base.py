"""The small base every hysteresis model derives from.

A model is a forward map with state: ``y, state = model.predict(u, dt=..., state=...)``.
The public methods validate; a subclass implements the hooks ``_predict``, ``_state_size``,
``_params`` and ``_from_params``. The model never keeps the state of a run: the caller passes
it in and gets it back, so one model object can drive many runs.

Direction
---------
``"forward"`` models map actuator input to output (``u`` [V] -> ``y`` [um]); ``"inverse"``
models map a desired output to the input that produces it, as the DEA paper identifies the
MPIM (displacement -> voltage, DIHC). The maths is the same; the direction and the units say
what the signals mean.
"""

from __future__ import annotations

import dataclasses
import typing
from abc import ABC
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, ClassVar, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, create_model

from hystctl.errors import InputError

if TYPE_CHECKING:
    from hystctl.models.compiled import CompiledModel

__all__ = ["HysteresisModel", "Signal", "FileSchema", "SignalSchema", "derived_keys",
           "derived_schema", "has_operators"]


@dataclass(frozen=True)
class Signal:
    """Name and unit of a signal (e.g. ``Signal("u", "V")``), and what it is.

    ``description`` is for people (``meta.json`` records it with the unit); two signals with
    the same name and unit are equal whatever their descriptions.
    """

    name: str = "u"
    unit: str = ""
    description: str = field(default="", compare=False)


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid")


class SignalSchema(_Strict):
    """``{name, unit}`` of a model's input or output in a model file."""

    name: str
    unit: str = ""


class FileSchema(_Strict):
    """The keys every model file has (:mod:`hystctl.files.modelfile`); a kind adds its own."""

    direction: Literal["forward", "inverse"] = "forward"
    input: SignalSchema = SignalSchema(name="u")
    output: SignalSchema = SignalSchema(name="y")
    thresholds: list[float] = Field(min_length=1)
    notes: str = ""
    fit: dict[str, Any] | None = None


#: the fields every model has (:class:`HysteresisModel`); a kind's own are the others
_COMMON = ("thresholds", "weights", "direction", "input", "output", "notes")


def _own_fields(cls) -> list[dataclasses.Field]:
    return [f for f in dataclasses.fields(cls) if f.init and f.name not in _COMMON]


def _file_type(tp):
    """The model file's type of a dataclass field's type: an array is a list of numbers."""
    if tp is np.ndarray:
        return list[float]
    args = typing.get_args(tp)
    if args and type(None) in args:  # X | None
        inner = [a for a in args if a is not type(None)]
        return _file_type(inner[0]) | None if len(inner) == 1 else tp
    return tp


def _plain(value):
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, tuple):
        return [_plain(v) for v in value]
    if isinstance(value, np.generic):
        return value.item()
    return value


def has_operators(cls) -> bool:
    """The kind's model file writes ``thresholds`` and ``weights`` (a class without operators
    declares ``thresholds`` with ``init=False``)."""
    return cls.__dataclass_fields__["thresholds"].init


def derived_keys(cls) -> dict[str, Any]:
    """The model file's keys of the class's own fields, in field order, as
    :func:`pydantic.create_model` takes them (``name: (type, Field(...))``).

    Each key is typed as the field (an ``ndarray`` is a list of numbers) with the field's
    default; a field without a default is required. A field's ``metadata={"file": {...}}``
    adds pydantic's rules (``min_length``, ``max_length``, ...), ``"required": True`` (a
    key the file must write although the class has a default) and ``"default"`` (the file's,
    when it is not the class's).
    """
    hints = typing.get_type_hints(cls)
    keys: dict[str, Any] = {}
    for f in _own_fields(cls):
        rules = dict(f.metadata.get("file", {}))
        if rules.pop("required", False):
            default = ...
        elif "default" in rules:
            default = rules.pop("default")
        elif f.default is not dataclasses.MISSING:
            default = _plain(f.default)
        elif f.default_factory is not dataclasses.MISSING:
            default = _plain(f.default_factory())
        else:
            default = ...
        keys[f.name] = (_file_type(hints[f.name]), Field(default, **rules))
    return keys


def _signal_default(cls, name: str) -> SignalSchema:
    sig = cls.__dataclass_fields__[name].default_factory()
    return SignalSchema(name=sig.name, unit=sig.unit)


def derived_schema(cls, keys: dict[str, Any] | None = None) -> type[BaseModel]:
    """The model-file schema of a model class, from its dataclass fields (named once).

    The common keys (:class:`FileSchema`), ``kind: <cls.kind>``, ``weights`` (a non-empty list)
    and the keys of the class's own fields (:func:`derived_keys`). A class without operators
    (:func:`has_operators`) has no ``thresholds`` and ``weights``: ``kind``, ``direction``
    (typed as the class's field), ``input`` and ``output`` (the class's defaults), its own
    keys, ``notes`` and ``fit``. ``keys`` replaces ``weights`` and the own keys (a kind whose
    file names or orders a key its own way builds them from :func:`derived_keys`).
    """
    kind = (Literal[cls.kind], ...)
    if has_operators(cls):
        if keys is None:
            keys = {"weights": (list[float], Field(min_length=1)), **derived_keys(cls)}
        return create_model(f"{cls.__name__}Schema", __base__=FileSchema, kind=kind, **keys)
    direction = typing.get_type_hints(cls)["direction"]
    return create_model(
        f"{cls.__name__}Schema", __base__=_Strict, kind=kind,
        direction=(direction if typing.get_origin(direction) is Literal
                   else Literal["forward", "inverse"], "forward"),
        input=(SignalSchema, _signal_default(cls, "input")),
        output=(SignalSchema, _signal_default(cls, "output")),
        **(derived_keys(cls) if keys is None else keys), notes=(str, ""),
        fit=(dict[str, Any] | None, None))


class _DerivedSchema:
    """``cls.Schema`` of a model class that does not write its own: :func:`derived_schema`."""

    def __get__(self, obj, cls) -> type[BaseModel]:
        if "__dataclass_fields__" not in cls.__dict__ or not cls.kind:
            return FileSchema  # while @dataclass builds the class, and for the base itself
        made = cls.__dict__.get("_derived_schema")
        if made is None:
            made = derived_schema(cls)
            cls._derived_schema = made
        return made


@dataclass
class HysteresisModel(ABC):
    """Base of PI, MPIM and rate-dependent PI models.

    Attributes
    ----------
    thresholds : ndarray, shape (m,)
        Operator thresholds ``r_i`` in input units, ascending, ``>= 0``.
    weights : ndarray, shape (m,)
        Operator weights (output units per input unit).
    direction : {"forward", "inverse"}
    input, output : Signal
    notes : str
        Free text kept in the model file (e.g. how it was identified).
    """

    kind: ClassVar[str] = ""
    #: model takes ``dt`` (rate-dependent)
    needs_dt: ClassVar[bool] = False
    #: input signals per sample (2 for a model of voltage and load, as the piezo paper's CRPI);
    #: ``predict`` takes shape (n,) for one, (n, n_inputs) for more
    n_inputs: ClassVar[int] = 1
    #: how the model is inverted (:class:`hystctl.inverse.InverseModel`): ``"numerical"``
    #: (the exact per-sample solve; a family's compiled one), ``"analytic"``; none: not
    #: invertible
    inverse_methods: ClassVar[tuple[str, ...]] = ()
    #: thresholds and weights are play-operator ones (an inverse checks them as such)
    play_operators: ClassVar[bool] = False
    #: the model file's schema of this kind (:mod:`hystctl.files.modelfile`); derived from
    #: the dataclass fields (:func:`derived_schema`) unless the kind writes its own
    Schema: ClassVar[type[BaseModel]] = _DerivedSchema()

    thresholds: np.ndarray
    weights: np.ndarray
    direction: str = "forward"
    input: Signal = field(default_factory=lambda: Signal("u", ""))
    output: Signal = field(default_factory=lambda: Signal("y", ""))
    notes: str = ""

    def __post_init__(self) -> None:
        from hystctl.operators import check_thresholds

        self.thresholds = check_thresholds(self.thresholds, name=f"{self.kind}.thresholds")
        self.weights = np.atleast_1d(np.asarray(self.weights, dtype=float))
        if self.weights.shape != self.thresholds.shape:
            raise InputError(
                f"{self.kind}.weights: expected {self.thresholds.size} values (one per threshold), "
                f"got {self.weights.size}"
            )
        if not np.all(np.isfinite(self.weights)):
            raise InputError(f"{self.kind}.weights: every weight must be a finite number")
        if self.direction not in ("forward", "inverse"):
            raise InputError(
                f"{self.kind}.direction: {self.direction!r} is not valid; "
                "use 'forward' or 'inverse'"
            )
        self._check()

    # -- hooks ---------------------------------------------------------------------------
    def _check(self) -> None:  # noqa: B027 - optional hook, empty by default
        """Validate the kind's own parameters (override)."""

    def _predict(self, u: np.ndarray, dt: float | None, state: np.ndarray):
        """Return ``(y, state)``; ``u`` is validated, ``state`` has ``state_size`` values.

        Default: the compiled step (:meth:`compiled`) over the samples.
        """
        cm = self.compiled()
        y, st = cm.sequences().forward(u, cm.state(state), cm.params)
        return y, st[: state.size]

    def _params(self) -> dict[str, Any]:
        """The kind's own parameters for the model file (plain lists and floats).

        Default: every own dataclass field (:func:`derived_schema`) that is not None.
        """
        return {f.name: _plain(v) for f in _own_fields(type(self))
                if (v := getattr(self, f.name)) is not None}

    def compiled(self) -> CompiledModel:
        """The family's compiled per-sample maps and this model's parameters
        (:mod:`hystctl.models.compiled`); the twin, the family feedforward and the exact
        numerical inverse run them.

        Raises
        ------
        InputError
            The kind has no compiled per-sample map (override).
        """
        raise InputError(f"{self.kind}: the model has no compiled per-sample map (compiled())")

    def check_inverse(self, input_range=None) -> None:  # noqa: B027 - optional hook
        """Raise :class:`~hystctl.errors.NotInvertibleError` unless the model is strictly
        increasing for every history (on ``input_range`` where that matters); override."""

    def _initial_state(self, u0: float, convention) -> np.ndarray:
        from hystctl.operators import initial_state

        return initial_state(self.thresholds, u0, convention)

    # -- public --------------------------------------------------------------------------
    @property
    def n_operators(self) -> int:
        """Number of play operators ``m``."""
        return int(self.thresholds.size)

    def initial_state(self, u0: float = 0.0, convention="zero") -> np.ndarray:
        """State before the first sample (see :mod:`hystctl.operators` for the conventions)."""
        return self._initial_state(float(u0), convention)

    def predict(self, u, *, dt: float | None = None, state=None) -> tuple[np.ndarray, np.ndarray]:
        """Model output for the input ``u``.

        Parameters
        ----------
        u : array_like, shape (n,) or (n, n_inputs)
            Input samples in the model's input units (one column per input when the model
            takes several, :attr:`n_inputs`).
        dt : float, optional
            Sample time in s; required by rate-dependent models.
        state : {"zero", "input"} or ndarray, optional
            Initial state: a convention or the state returned by an earlier call
            (default ``"zero"``, the papers' convention).

        Returns
        -------
        y : ndarray, shape (n,)
            Output in the model's output units.
        state : ndarray
            Final state, to continue the run with another call.
        """
        u = np.ascontiguousarray(u, dtype=float)
        if self.n_inputs == 1 and (u.ndim != 1 or u.size == 0):
            raise InputError(f"{self.kind}.predict: expected a non-empty 1-D input, got {u.shape}")
        if self.n_inputs > 1 and (u.ndim != 2 or u.shape[0] == 0 or u.shape[1] != self.n_inputs):
            raise InputError(f"{self.kind}.predict: expected {self.n_inputs} input columns, shape "
                             f"(n, {self.n_inputs}) with n > 0, got {u.shape}")
        if not np.all(np.isfinite(u)):
            raise InputError(f"{self.kind}.predict: the input contains NaN or infinite values")
        if self.needs_dt:
            if dt is None or not np.isfinite(dt) or dt <= 0:
                raise InputError(f"{self.kind}.predict: a sample time dt > 0 (s) is required")
        if state is None or isinstance(state, str):
            state = self.initial_state(u[0], state or "zero")
        else:
            state = np.array(state, dtype=float)
            expected = self.initial_state(u[0], "zero").shape
            if state.shape != expected:
                raise InputError(
                    f"{self.kind}.predict: state has shape {state.shape}, expected {expected}"
                )
        return self._predict(u, dt, state)

    def __call__(self, u, **kw) -> np.ndarray:
        """Shorthand for ``predict(u, **kw)[0]``."""
        return self.predict(u, **kw)[0]

    @classmethod
    def from_schema(cls, spec: BaseModel, build: Callable[[str], HysteresisModel]):
        """Build the model from its validated model-file schema (:mod:`hystctl.files.modelfile`).

        ``build(key)`` builds a nested model file found under ``key`` (used by ``inverse``).
        """
        return cls(**cls._common(spec), **cls._own(spec))

    @classmethod
    def _common(cls, spec) -> dict[str, Any]:
        d: dict[str, Any] = {"thresholds": spec.thresholds} if has_operators(cls) else {}
        d.update(
            direction=spec.direction,
            input=Signal(spec.input.name, spec.input.unit),
            output=Signal(spec.output.name, spec.output.unit),
            notes=spec.notes,
        )
        return d

    @classmethod
    def _own(cls, spec) -> dict[str, Any]:
        """The kind's own constructor arguments from its schema.

        Default: ``weights`` (a class with operators) and every own dataclass field, as the
        schema read them (a list for a tuple field becomes a tuple).
        """
        d: dict[str, Any] = {"weights": spec.weights} if has_operators(cls) else {}
        for f in _own_fields(cls):
            v = getattr(spec, f.name)
            d[f.name] = tuple(v) if isinstance(v, list) and "tuple" in str(f.type) else v
        return d

    def to_dict(self) -> dict[str, Any]:
        """Plain-data form written to a model file (see :mod:`hystctl.files.modelfile`)."""
        d: dict[str, Any] = {
            "kind": self.kind,
            "direction": self.direction,
            "input": {"name": self.input.name, "unit": self.input.unit},
            "output": {"name": self.output.name, "unit": self.output.unit},
        }
        if has_operators(type(self)):
            d["thresholds"] = [float(x) for x in self.thresholds]
            d["weights"] = [float(x) for x in self.weights]
        d.update(self._params())
        if self.notes:
            d["notes"] = self.notes
        return d

    def copy(self, **changes):
        """A copy with some fields replaced (``model.copy(weights=...)``)."""
        return dataclasses.replace(self, **changes)
