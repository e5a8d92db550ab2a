"""Portable C99 generated from a controller: the compensator on the real-time target.

=====================================  ========================================================
:func:`plan_from_spec`                 the controller of a spec's run, with its loop's limits
:func:`plan_from_model_file`           the inverse of a model file (DIHC, eqs. 16-18, exact)
:func:`plan_for`                       the plan of a controller already built
:func:`generate`                       ``NAME.h``, ``NAME.c``, ``NAME_selftest.c``, ``NAME.json``
:func:`compile_library`, :class:`Library`   the system compiler, and ctypes
:func:`reference_commands`             the project's compiled step on the same inputs
=====================================  ========================================================

What is generated and how it is checked: ``docs/codegen.md``.
"""

from __future__ import annotations

from hystctl.codegen.build import CFLAGS, CompileError, Library, compile_library, find_compiler
from hystctl.codegen.check import compare, reference_commands, test_inputs
from hystctl.codegen.plan import (
    PRECISIONS,
    Plan,
    plan_for,
    plan_from_file,
    plan_from_model_file,
    plan_from_spec,
)
from hystctl.codegen.render import TOLERANCES, Generated, generate

__all__ = [
    "Plan",
    "plan_for",
    "plan_from_spec",
    "plan_from_file",
    "plan_from_model_file",
    "generate",
    "Generated",
    "compile_library",
    "find_compiler",
    "Library",
    "CompileError",
    "CFLAGS",
    "reference_commands",
    "test_inputs",
    "compare",
    "TOLERANCES",
    "PRECISIONS",
]
