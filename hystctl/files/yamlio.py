"""Safe YAML reading with source positions, and pydantic validation errors as ``file:line``.

Both model files and experiment specs go through :func:`load_yaml` and :func:`validate`,
so every bad file is reported the same way::

    experiments/dea/table2.yaml:14: controller.kind: unknown kind 'pid'; valid: none, pi, ...

Only YAML's plain types are constructed (``yaml.SafeLoader``): a tag that would build a Python
object is an error, not an object. A file is bounded before it costs anything (see
:mod:`hystctl.resources`): its size is checked before it is read, and its nodes before they are
constructed: a duplicate key is an error naming both lines (YAML says keys are unique; PyYAML
would silently keep the last), a recursive alias is an error, and aliases may not expand the
document by more than a few thousand nodes (a "billion laughs" file is ~1 kB of text that
expands to 1e9 nodes).
"""

from __future__ import annotations

import os
import stat
from pathlib import Path
from typing import Any, TypeVar

import yaml
from pydantic import BaseModel, TypeAdapter, ValidationError

from hystctl.errors import HystctlError
from hystctl.resources import LIMITS, limit

__all__ = ["YamlDoc", "load_yaml", "validate", "format_validation_error", "dump_yaml"]

M = TypeVar("M", bound=BaseModel)
Path_t = tuple[str | int, ...]


class _Loader(getattr(yaml, "CSafeLoader", yaml.SafeLoader)):  # type: ignore[misc]
    """SafeLoader on libyaml's parser when PyYAML has it (the wheels do), with two shortcuts.

    Measured on an 8 MB model file (400 000 numbers): parsing took 3.8 s with ``CSafeLoader``,
    2.2 s with the shortcuts (all of :func:`load_yaml`, checks and line index included), and
    21 s with the pure-Python parser run twice (compose, then load) as before.
    The values are the same: only work that cannot change them is skipped.
    """

    def resolve(self, kind, value, implicit):
        # BaseResolver.resolve builds a new list (resolvers + wildcard resolvers) for every
        # scalar; SafeLoader registers no wildcard or path resolvers, so look up directly
        if kind is yaml.ScalarNode and implicit[0] and not self.yaml_path_resolvers \
                and None not in self.yaml_implicit_resolvers:
            for tag, regexp in self.yaml_implicit_resolvers.get(value[:1], ()):
                if regexp.match(value):
                    return tag
            return self.DEFAULT_SCALAR_TAG
        return super().resolve(kind, value, implicit)

    def construct_yaml_float(self, node):
        # the node already matched YAML's float pattern; Python's float() reads the usual
        # forms (1.5, -2e-3, 1_000.5) identically, and the rest (.inf, 1:30.5) fall through
        try:
            return float(node.value)
        except ValueError:
            return super().construct_yaml_float(node)


    def construct_yaml_int(self, node):
        # Python refuses to convert an integer of more than 4300 digits (a ValueError deep in
        # the constructor); no value hystctl takes needs more than a float's 309 digits
        if len(node.value) > _MAX_INT_DIGITS and (digits := sum(
                c.isdigit() for c in node.value)) > _MAX_INT_DIGITS:
            raise yaml.MarkedYAMLError(
                None, None, f"an integer of {digits} digits ({node.value[:12]}...); no value "
                f"here takes more than {_MAX_INT_DIGITS} digits", node.start_mark)
        return super().construct_yaml_int(node)


#: the most digits an integer of a YAML file may have (a float's range is 1e308)
_MAX_INT_DIGITS = 309

_Loader.add_constructor("tag:yaml.org,2002:float", _Loader.construct_yaml_float)
_Loader.add_constructor("tag:yaml.org,2002:int", _Loader.construct_yaml_int)


class YamlDoc:
    """A parsed YAML document with a map from field paths to 1-based line numbers.

    Attributes
    ----------
    data : Any
        The plain Python value (dicts, lists, str, int, float, bool, None).
    source : str
        Where it came from (a file path or ``"<string>"``), used in messages.
    lines : dict
        ``{("controller", "kind"): 14, ...}``; the root is ``()``.
    """

    def __init__(self, data: Any, source: str, lines: dict[Path_t, int]) -> None:
        self.data = data
        self.source = source
        self.lines = lines

    def line_of(self, path: Path_t) -> int | None:
        """Line of ``path`` or of its nearest ancestor present in the document."""
        path = tuple(path)
        while path:
            if path in self.lines:
                return self.lines[path]
            path = path[:-1]
        return self.lines.get(())

    def where(self, path: Path_t) -> str:
        """``file:line`` for ``path`` (``file`` alone when no line is known)."""
        line = self.line_of(path)
        return f"{self.source}:{line}" if line else self.source


def _index_lines(node: yaml.Node, path: Path_t, out: dict[Path_t, int]) -> None:
    # recursion is safe: _check_nodes has bounded the depth and the expanded size
    out.setdefault(path, node.start_mark.line + 1)
    if isinstance(node, yaml.MappingNode):
        for key_node, value_node in node.value:
            key = key_node.value if isinstance(key_node, yaml.ScalarNode) else str(key_node)
            child = (*path, key)
            out[child] = key_node.start_mark.line + 1
            if not isinstance(value_node, yaml.ScalarNode):
                _index_lines(value_node, child, out)
    elif isinstance(node, yaml.SequenceNode):
        for i, item in enumerate(node.value):
            child = (*path, i)
            out[child] = item.start_mark.line + 1
            if not isinstance(item, yaml.ScalarNode):
                _index_lines(item, child, out)


_MERGE_TAG = "tag:yaml.org,2002:merge"


def _key_of(node: yaml.Node, constructor: yaml.constructor.SafeConstructor) -> Any:
    """The key a mapping's key node stands for (``yes`` and ``true`` are the same key), or
    ``None`` when it is not a plain hashable scalar (left to the constructor to report)."""
    if not isinstance(node, yaml.ScalarNode):
        return None
    if node.tag == _MERGE_TAG:
        return ("<<",)  # two merge keys in one mapping are duplicates too
    try:
        key = constructor.construct_object(node, deep=True)
        hash(key)
    except (yaml.YAMLError, TypeError):
        return None
    return key  # 1, 1.0 and true are one key of the constructed dict, so duplicates too


def _check_duplicates(node: yaml.MappingNode, src: str, error, constructor) -> None:
    seen: dict[Any, int] = {}
    for key_node, _ in node.value:
        key = _key_of(key_node, constructor)
        if key is None:
            continue
        line = key_node.start_mark.line + 1
        if key in seen:
            raise error(
                f"{src}:{line}: duplicate key {key_node.value!r} (first at line {seen[key]}); "
                "a key may appear once in a mapping: remove or rename one of them"
            )
        seen[key] = line


def _check_nodes(root: yaml.Node, src: str, error, *, max_alias_nodes: float,
                 max_depth: float) -> None:
    """Refuse recursive aliases, alias expansion beyond ``max_alias_nodes``, nesting deeper
    than ``max_depth`` and duplicate keys, in one pass over the composed (unexpanded) nodes.

    Composing never expands an alias (it is a second reference to the same node), so this
    pass costs one visit per distinct node; what an alias *would* cost everywhere after
    (constructing, indexing lines, validating, dumping into meta.json) is the expanded size
    counted here: a shared node adds its whole subtree each time it is referenced again.
    """
    if isinstance(root, yaml.ScalarNode):
        return
    constructor = yaml.constructor.SafeConstructor()
    size: dict[int, int] = {}  # expanded nodes of each finished collection
    height: dict[int, int] = {}
    on_path: set[int] = set()
    extra = 0

    def line(n: yaml.Node) -> int:
        return n.start_mark.line + 1

    def enter(n: yaml.Node, depth: int) -> list:
        if depth > max_depth:
            raise error(
                f"{src}:{line(n)}: YAML nesting is deeper than {max_depth:g} levels; "
                f"flatten the document (or raise {LIMITS['yaml_depth'].env})"
            )
        if isinstance(n, yaml.MappingNode):
            _check_duplicates(n, src, error, constructor)
            kids = [c for pair in n.value for c in pair]
        else:
            kids = n.value
        on_path.add(id(n))
        # frame: node, children, next child, depth, expanded size, height, line of last key
        return [n, kids, 0, depth, 1, 1, line(n)]

    stack = [enter(root, 1)]
    while stack:
        frame = stack[-1]
        node, kids, i, depth = frame[0], frame[1], frame[2], frame[3]
        is_map = isinstance(node, yaml.MappingNode)
        pushed = False
        while i < len(kids):
            child = kids[i]
            i += 1
            if is_map and i % 2 == 1:  # a key
                frame[6] = line(child)
            if isinstance(child, yaml.ScalarNode):
                frame[4] += 1
                continue
            cid = id(child)
            if cid in on_path:
                raise error(
                    f"{src}:{frame[6]}: recursive YAML alias: the node anchored at line "
                    f"{line(child)} contains itself, so it has no finite value; replace the "
                    "alias by the values it stands for"
                )
            if cid in size:  # an alias of a node already seen: counts again in full
                extra += size[cid]
                frame[4] += size[cid]
                frame[5] = max(frame[5], height[cid] + 1)
                if extra > max_alias_nodes:
                    raise error(
                        f"{src}:{frame[6]}: YAML aliases expand the document by more than "
                        f"{max_alias_nodes:,.0f} nodes (the node anchored at line {line(child)}"
                        f" alone is {size[cid]:,} nodes, referenced again here); a file this "
                        "repetitive is refused ('billion laughs'); write the values out, or "
                        f"raise {LIMITS['yaml_alias_nodes'].env}"
                    )
                if depth + height[cid] > max_depth:
                    raise error(
                        f"{src}:{frame[6]}: YAML nesting is deeper than {max_depth:g} levels "
                        f"through the alias of line {line(child)}; flatten the document (or "
                        f"raise {LIMITS['yaml_depth'].env})"
                    )
                continue
            frame[2] = i
            stack.append(enter(child, depth + 1))
            pushed = True
            break
        if pushed:
            continue
        stack.pop()
        on_path.discard(id(node))
        size[id(node)] = frame[4]
        height[id(node)] = frame[5]
        if stack:
            stack[-1][4] += frame[4]
            stack[-1][5] = max(stack[-1][5], frame[5] + 1)


def _read_bounded(path: Path, src: str, cap: float, error) -> str:
    """The text of ``path``, refusing (before reading it) a file larger than ``cap`` bytes."""
    try:
        with open(path, "rb") as fh:
            st = os.fstat(fh.fileno())
            if stat.S_ISDIR(st.st_mode):
                raise IsADirectoryError
            if stat.S_ISREG(st.st_mode) and st.st_size > cap:
                _too_big(src, st.st_size, cap, error)
            # a FIFO or device has no size: read one byte past the limit to know
            raw = fh.read(int(cap) + 1)
    except FileNotFoundError:
        raise error(f"{src}: no such file") from None
    except IsADirectoryError:
        raise error(f"{src}: is a directory, expected a YAML file") from None
    except OSError as exc:
        raise error(f"{src}: cannot read: {exc.strerror or exc}") from None
    if len(raw) > cap:
        _too_big(src, None, cap, error)
    try:
        return raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        line = raw[: exc.start].count(b"\n") + 1
        raise error(f"{src}:{line}: cannot read: not UTF-8 text ({exc.reason} at byte "
                    f"{exc.start}); save the file as UTF-8") from None


def _too_big(src: str, size: int | None, cap: float, error) -> None:
    if size is None:
        got = "more than that"
    else:
        got = f"{size / 1e6:.1f} MB" if size >= 1e5 else f"{size:,} bytes"
    raise error(
        f"{src}: {got} is beyond the {cap / 1e6:g} MB limit for YAML files (specs, model "
        f"files); refused before parsing; raise it with {LIMITS['yaml_mb'].env}=N (MB) if "
        "this file is meant to be this large"
    )


def load_yaml(
    text_or_path: str | Path,
    *,
    source: str | None = None,
    error=HystctlError,
    max_bytes: float | None = None,
) -> YamlDoc:
    """Parse YAML safely and within bounds, keeping the line of every key and list item.

    Parameters
    ----------
    text_or_path : str or Path
        A :class:`~pathlib.Path` to read, or YAML text.
    source : str, optional
        Name used in messages; defaults to the path, or ``"<string>"``.
    error : type of HystctlError
        Class raised on failure (``ModelFileError`` or ``SpecError``).
    max_bytes : float, optional
        Largest file accepted [bytes]; default :func:`hystctl.resources.limit` ``("yaml_mb")``
        (10 MB, ``HYSTCTL_MAX_YAML_MB``). Checked before the file is read.

    Raises
    ------
    HystctlError
        File missing, unreadable or beyond ``max_bytes``, YAML syntax error, a tag that would
        build an object, a duplicate key (both lines named), a recursive alias, aliases
        expanding to more than ``yaml_alias_nodes`` extra nodes, or nesting deeper than
        ``yaml_depth``; the message carries ``file:line``.

    Notes
    -----
    The text is parsed once, by libyaml when PyYAML has it (about 6x faster than the pure
    Python parser, which the previous version ran twice: a 50 MB model file took 53 s), and
    the nodes are checked before anything is constructed from them.
    """
    cap = max_bytes if max_bytes is not None else limit("yaml_mb", error=error) * 1e6
    if isinstance(text_or_path, Path):
        src = source or str(text_or_path)
        text = _read_bounded(text_or_path, src, cap, error)
    else:
        src = source or "<string>"
        text = text_or_path
        if len(text) > cap:
            _too_big(src, len(text.encode("utf-8")), cap, error)
    loader = _Loader(text)
    try:
        node = loader.get_single_node()
        if node is not None:
            _check_nodes(node, src, error,
                         max_alias_nodes=limit("yaml_alias_nodes", error=error),
                         max_depth=limit("yaml_depth", error=error))
        data = loader.construct_document(node) if node is not None else None
    except yaml.MarkedYAMLError as exc:
        mark = exc.problem_mark or exc.context_mark
        line = f":{mark.line + 1}" if mark is not None else ""
        what = exc.problem or str(exc)
        if isinstance(exc, yaml.constructor.ConstructorError):
            what = (
                f"{what}; only plain YAML (maps, lists, numbers, strings) is accepted, "
                "tags that construct objects are refused"
            )
        raise error(f"{src}{line}: YAML error: {what}") from None
    except yaml.YAMLError as exc:
        raise error(f"{src}: YAML error: {exc}") from None
    except RecursionError:  # the pure-Python parser on deep nesting (libyaml stops at 1000)
        raise error(f"{src}: YAML nesting is too deep to parse; flatten the document") from None
    finally:
        loader.dispose()
    lines: dict[Path_t, int] = {}
    if node is not None:
        _index_lines(node, (), lines)
    return YamlDoc(data, src, lines)


def format_validation_error(exc: ValidationError, doc: YamlDoc, prefix: Path_t = ()) -> str:
    """One line per problem: ``file:line: field.path: message``.

    ``prefix`` is the path in ``doc`` of the value that was validated (``()`` for the root).
    """
    out = []
    for err in exc.errors(include_url=False):
        loc = tuple(prefix) + tuple(err.get("loc", ()))
        # pydantic inserts the discriminator tag into loc (e.g. ('plant', 'dea_twin', 'x')):
        # keep only the parts that exist in the document for the line lookup and the name.
        doc_path: list[str | int] = []
        node: Any = doc.data
        for part in loc:
            if isinstance(node, dict) and part in node:
                doc_path.append(part)
                node = node[part]
            elif isinstance(node, list) and isinstance(part, int) and part < len(node):
                doc_path.append(part)
                node = node[part]
            elif err["type"] in ("extra_forbidden", "missing") and part == loc[-1]:
                doc_path.append(part)
            # else: a union tag or a name pydantic added; skip it
        field = ".".join(str(p) for p in doc_path) or "(top level)"
        msg = err["msg"]
        if err["type"] == "extra_forbidden":
            msg = "unknown key (not a field here; check the spelling)"
        elif err["type"] == "missing":
            msg = "required key is missing"
        out.append(f"{doc.where(tuple(doc_path))}: {field}: {msg}")
    return "\n".join(out)


def validate(model, doc: YamlDoc, *, error=HystctlError, path: Path_t = ()):
    """Validate the value at ``path`` of ``doc`` against ``model``.

    Parameters
    ----------
    model : type of pydantic.BaseModel, or pydantic.TypeAdapter
        What the value must be (a model class, or an adapter for a union).
    doc : YamlDoc
    error : type of HystctlError
        Raised with one ``file:line: field.path: message`` line per problem.
    path : tuple
        Where the value sits in the document (field paths in messages are full paths).
    """
    data = doc.data
    for part in path:
        data = data[part]
    try:
        if isinstance(model, TypeAdapter):
            out = model.validate_python(data)
        else:
            out = model.model_validate(data)
    except ValidationError as exc:
        raise error(format_validation_error(exc, doc, path)) from None
    bad = _bool_as_number(data, out, tuple(path))
    if bad is not None:
        field = ".".join(str(p) for p in bad) or "(top level)"
        raise error(f"{doc.where(bad)}: {field}: expected a number, got a boolean "
                    f"({str(_at(doc.data, bad)).lower()}); write the number")
    return out


def _at(data: Any, path: Path_t) -> Any:
    for part in path:
        data = data[part]
    return data


def _bool_as_number(raw: Any, value: Any, path: Path_t) -> Path_t | None:
    """Where a YAML boolean became a number (pydantic reads ``true`` as 1 or 1.0 for a
    numeric field: a weight of ``[true, false]`` would be ``[1, 0]``), else None."""
    if isinstance(raw, bool):
        ok = isinstance(value, bool) or not isinstance(value, int | float)
        return None if ok else path
    if isinstance(raw, dict):
        for key, sub in raw.items():
            if isinstance(value, BaseModel):
                name = key if key in type(value).model_fields else next(
                    (n for n, f in type(value).model_fields.items() if f.alias == key), None)
                if name is None:
                    continue
                got = getattr(value, name, None)
            elif isinstance(value, dict):
                got = value.get(key)
            else:
                continue
            found = _bool_as_number(sub, got, (*path, key))
            if found is not None:
                return found
    elif isinstance(raw, list) and isinstance(value, list | tuple) and len(raw) == len(value):
        for i, (sub, got) in enumerate(zip(raw, value, strict=True)):
            found = _bool_as_number(sub, got, (*path, i))
            if found is not None:
                return found
    return None


def dump_yaml(data: Any) -> str:
    """YAML text with keys in insertion order and floats at full precision."""
    return yaml.safe_dump(data, sort_keys=False, default_flow_style=None, width=100)
