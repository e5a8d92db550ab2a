"""A controller kind's parameters, declared once on its dataclass; the spec schema derived.

A parameter a spec may set is a dataclass field declared with :func:`param`: its default, its
bounds and its description (the keywords of :func:`pydantic.Field`) sit beside the field, and
:func:`spec_model` builds the kind's pydantic schema (``controller: {kind: ..., ...}``) from
those fields, so the constructor and the spec cannot disagree. Fields declared without
:func:`param` (the sample time, the limits, the normalization, a model, the two-level
structure's fixed slots) are set by hystctl, not by a spec.
"""

from __future__ import annotations

import dataclasses
import typing
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, create_model

__all__ = ["param", "spec_model", "StrictSpec"]

#: the metadata key of a spec parameter
_KEY = "spec"


class StrictSpec(BaseModel):
    """Base of every derived schema: unknown keys are errors (a typo is never ignored)."""

    model_config = ConfigDict(extra="forbid")


def param(default: Any = dataclasses.MISSING, *, spec_type: Any = None, **field: Any):
    """A dataclass field that is a spec parameter of its kind.

    Parameters
    ----------
    default : object, optional
        The default of the constructor and of the spec; omitted: the spec requires the key
        (the constructor's default is then ``None``).
    spec_type : type, optional
        The type the spec accepts when it differs from the field's (a ``dict`` the
        constructor turns into a part, a file name it reads).
    **field
        :func:`pydantic.Field` keywords: ``ge``, ``gt``, ``le``, ``lt``, ``description``...
    """
    meta = {_KEY: {"field": field, "type": spec_type,
                   "required": default is dataclasses.MISSING}}
    return dataclasses.field(default=None if default is dataclasses.MISSING else default,
                             metadata=meta)


def spec_model(cls, name: str) -> type[BaseModel]:
    """The spec schema of controller class ``cls``: ``kind``, ``name`` and its :func:`param`
    fields, on ``cls.spec_base`` (a kind's own validators).

    ``name`` is the module-level name the kind's module binds it to (``PISpec =
    spec_model(PIController, "PISpec")``): the schema is then importable, so a run's spec
    pickles to a worker process by reference.
    """
    hints = typing.get_type_hints(cls)
    fields: dict[str, Any] = {"kind": (Literal[cls.kind], ...), "name": (str | None, None)}
    for f in dataclasses.fields(cls):
        meta = f.metadata.get(_KEY)
        if meta is None:
            continue
        default = ... if meta["required"] else f.default
        fields[f.name] = (meta["type"] or hints[f.name], Field(default, **meta["field"]))
    doc = (cls.__doc__ or "").strip().splitlines()
    made = create_model(name, __base__=cls.spec_base, __module__=cls.__module__,
                        __doc__=f"Spec of ``controller: {{kind: {cls.kind}}}``: "
                                + (doc[0] if doc else ""), **fields)
    made.__qualname__ = name
    return made
