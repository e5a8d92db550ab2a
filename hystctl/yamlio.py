"""Safe YAML reading with source positions, and pydantic validation errors as ``file:line``.

Both model files and experiment specs go through :func:`load_yaml` and :func:`validate`,
so every bad file is reported the same way::

    experiments/dea/table2.yaml:14: controller.kind: unknown kind 'pid'; valid: none, pi, ...

Only YAML's plain types are constructed (``yaml.SafeLoader``): a tag that would build a Python
object is an error, not an object.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, TypeVar

import yaml
from pydantic import BaseModel, TypeAdapter, ValidationError

from hystctl.errors import HystctlError

__all__ = ["YamlDoc", "load_yaml", "validate", "format_validation_error", "dump_yaml"]

M = TypeVar("M", bound=BaseModel)
Path_t = tuple[str | int, ...]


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
    out.setdefault(path, node.start_mark.line + 1)
    if isinstance(node, yaml.MappingNode):
        for key_node, value_node in node.value:
            key = key_node.value if isinstance(key_node, yaml.ScalarNode) else str(key_node)
            child = (*path, key)
            out[child] = key_node.start_mark.line + 1
            _index_lines(value_node, child, out)
            out[child] = key_node.start_mark.line + 1
    elif isinstance(node, yaml.SequenceNode):
        for i, item in enumerate(node.value):
            child = (*path, i)
            out[child] = item.start_mark.line + 1
            _index_lines(item, child, out)


def load_yaml(
    text_or_path: str | Path, *, source: str | None = None, error=HystctlError
) -> YamlDoc:
    """Parse YAML safely, keeping the line of every key and list item.

    Parameters
    ----------
    text_or_path : str or Path
        A :class:`~pathlib.Path` to read, or YAML text.
    source : str, optional
        Name used in messages; defaults to the path, or ``"<string>"``.
    error : type of HystctlError
        Class raised on failure (``ModelFileError`` or ``SpecError``).

    Raises
    ------
    HystctlError
        File missing or unreadable, YAML syntax error, or a tag that would build an object;
        the message carries ``file:line``.
    """
    if isinstance(text_or_path, Path):
        src = source or str(text_or_path)
        try:
            text = text_or_path.read_text(encoding="utf-8")
        except FileNotFoundError:
            raise error(f"{src}: no such file") from None
        except IsADirectoryError:
            raise error(f"{src}: is a directory, expected a YAML file") from None
        except (OSError, UnicodeDecodeError) as exc:
            raise error(f"{src}: cannot read: {exc}") from None
    else:
        src = source or "<string>"
        text = text_or_path
    try:
        node = yaml.compose(text, Loader=yaml.SafeLoader)
        data = yaml.load(text, Loader=yaml.SafeLoader)  # noqa: S506 - SafeLoader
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
            return model.validate_python(data)
        return model.model_validate(data)
    except ValidationError as exc:
        raise error(format_validation_error(exc, doc, path)) from None


def dump_yaml(data: Any) -> str:
    """YAML text with keys in insertion order and floats at full precision."""
    return yaml.safe_dump(data, sort_keys=False, default_flow_style=None, width=100)
