"""The house rules, from the package's import graph and call sites (ast, every import).

* no import cycle (module-level or inside a function; a package importing its own
  submodules is its table of contents, not a cycle), with a registry's string targets
  (``Registry("part", "module:Base")``, ``X.add("kind", "module:Class")``) counted as imports
  of the module that lists them;
* the layers of ``docs/architecture.md``: a module imports only its own layer or lower ones;
* core maths (signals, operators, models, identify, inverse, metrics) never imports the CLI,
  the report, rich, matplotlib, typer or pyserial;
* only the CLI imports typer or rich, prints, or exits;
* the report never prints or exits.
"""

from __future__ import annotations

import ast
from pathlib import Path

import numpy as np
import pytest
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

PKG = Path(__file__).resolve().parents[2] / "hystctl"
CORE = ("hystctl.signals", "hystctl.operators", "hystctl.models", "hystctl.identify",
        "hystctl.inverse", "hystctl.metrics.tracking")


def _modules() -> dict[str, Path]:
    mods = {}
    for p in PKG.rglob("*.py"):
        parts = list(p.relative_to(PKG.parent).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        mods[".".join(parts)] = p
    return mods


MODS = _modules()


def _resolve(name: str) -> str | None:
    while name and name not in MODS:
        name = name.rpartition(".")[0]
    return name or None


def _imports(mod: str, path: Path) -> tuple[set[str], set[str]]:
    """``(internal modules imported, top-level external packages imported)``."""
    pkg = mod if path.name == "__init__.py" else mod.rpartition(".")[0]
    internal, external = set(), set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        names: list[str] = []
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                up = pkg.split(".")[: len(pkg.split(".")) - node.level + 1]
                base = ".".join(up + ([base] if base else []))
            names = [base] + [f"{base}.{a.name}" for a in node.names]
        for n in names:
            external.add(n.split(".")[0])
            t = _resolve(n)
            if t and t != mod and not mod.startswith(t + ".") and not t.startswith(mod + "."):
                internal.add(t)
    for target in _registry_targets(path):
        t = _resolve(target)
        if t and t != mod:
            internal.add(t)
    return internal, external


def _registry_targets(path: Path) -> list[str]:
    """The ``"hystctl.module"`` of every string target a registry in ``path`` names."""
    out = []
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if not isinstance(node, ast.Call):
            continue
        f = node.func
        name = f.id if isinstance(f, ast.Name) else getattr(f, "attr", "")
        if name not in ("Registry", "add"):
            continue
        for a in node.args[:3]:
            if (isinstance(a, ast.Constant) and isinstance(a.value, str)
                    and a.value.startswith("hystctl.") and ":" in a.value):
                out.append(a.value.partition(":")[0])
    return out


GRAPH = {m: _imports(m, p) for m, p in MODS.items()}


def _cycles() -> list[list[str]]:
    # the strongly connected components of more than one module
    edges = {m: GRAPH[m][0] for m in MODS}
    names = sorted(edges)
    at = {m: i for i, m in enumerate(names)}
    pairs = np.array([(at[a], at[b]) for a in names for b in edges[a] if b in at],
                     dtype=int).reshape(-1, 2)
    graph = coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])),
                       shape=(len(names), len(names)))
    _, label = connected_components(graph, directed=True, connection="strong")
    comps: dict[int, list[str]] = {}
    for m, c in zip(names, label, strict=True):
        comps.setdefault(int(c), []).append(m)
    return sorted(c for c in comps.values() if len(c) > 1)


def _is(mod: str, prefixes) -> bool:
    return any(mod == p or mod.startswith(p + ".") for p in prefixes)


def test_the_graph_is_the_package():
    assert len(MODS) > 40 and "hystctl.loop.template" in MODS and "hystctl.cli" in MODS


def test_no_import_cycles():
    assert _cycles() == []


def test_registry_targets_count_as_imports():
    assert "hystctl.plants.dea_twin" in GRAPH["hystctl.plants"][0]
    assert "hystctl.stages.crpi" in GRAPH["hystctl.stages"][0]


#: the layers, lowest first (docs/architecture.md); a module may import its own layer and below
LAYERS = [
    ("foundation", ("hystctl.errors", "hystctl.registry", "hystctl.units", "hystctl.noise",
                    "hystctl.resources", "hystctl.interrupts", "hystctl.safeio")),
    ("maths", ("hystctl.operators", "hystctl.metrics", "hystctl.signals", "hystctl.models",
               "hystctl.identify", "hystctl.inverse")),
    ("files", ("hystctl.files", "hystctl.rundir")),
    ("parts", ("hystctl.plants", "hystctl.controllers", "hystctl.learning", "hystctl.loop")),
    ("spec", ("hystctl.spec", "hystctl.stages")),
    ("engine", ("hystctl.engine",)),
    ("outputs", ("hystctl.playback", "hystctl.rig", "hystctl.report", "hystctl.codegen")),
    ("entry", ("hystctl.cli", "hystctl.api")),
]


def _layer(mod: str) -> int:
    best = (-1, -1)
    for i, (_, prefixes) in enumerate(LAYERS):
        for p in prefixes:
            if _is(mod, (p,)) and len(p) > best[1]:
                best = (i, len(p))
    return best[0]


def test_every_module_has_a_layer():
    assert [m for m in MODS if m != "hystctl" and _layer(m) < 0] == []


@pytest.mark.parametrize("mod", sorted(m for m in MODS if m != "hystctl"))
def test_imports_go_down_the_layers(mod):
    up = sorted(t for t in GRAPH[mod][0] if t != "hystctl" and _layer(t) > _layer(mod))
    assert up == [], f"{mod} ({LAYERS[_layer(mod)][0]}) imports a higher layer: " + ", ".join(
        f"{t} ({LAYERS[_layer(t)][0]})" for t in up)


def test_a_planted_cycle_is_found(monkeypatch):
    # the checker itself: a cycle added to the graph is reported
    monkeypatch.setitem(GRAPH, "hystctl.metrics.tracking", ({"hystctl.engine.track"}, set()))
    assert any("hystctl.metrics.tracking" in c and "hystctl.engine.track" in c for c in _cycles())


@pytest.mark.parametrize("mod", sorted(m for m in MODS if _is(m, CORE)))
def test_core_maths_stays_in_its_room(mod):
    internal, external = GRAPH[mod]
    assert not any(_is(t, ("hystctl.cli", "hystctl.report")) for t in internal), internal
    assert not external & {"typer", "rich", "matplotlib", "serial"}, external


@pytest.mark.parametrize("mod", sorted(m for m in MODS if not _is(m, ("hystctl.cli",))))
def test_only_the_cli_prints_exits_or_knows_typer_and_rich(mod):
    _, external = GRAPH[mod]
    assert not external & {"typer", "rich"}, f"{mod} imports {external & {'typer', 'rich'}}"
    tree = ast.parse(MODS[mod].read_text(encoding="utf-8"))
    for node in ast.walk(tree):
        if isinstance(node, ast.Call):
            f = node.func
            name = f.id if isinstance(f, ast.Name) else (
                f"{getattr(f.value, 'id', '')}.{f.attr}" if isinstance(f, ast.Attribute) else "")
            assert name not in ("print", "exit", "quit", "sys.exit", "os._exit"), \
                f"{mod}:{node.lineno} calls {name}()"
