"""The runnable blocks of the Markdown pages, for tests/system/test_docs_run.py.

A block is a fenced code block whose info string is ``sh``, ``bash``, ``console`` or
``python``. The HTML comment ``<!-- doc-test: skip (REASON) -->`` on the line(s) just before
the fence (blank lines between are allowed) marks a block that cannot run here; the test
reports REASON. A block of any language after ``<!-- doc-test: file NAME -->`` is a file the
reader saves (a spec to copy): the test writes it to NAME, in document order. A shell block is
cut into commands: a line ending in ``\\`` continues on the next, a ``#`` comment outside
quotes is dropped, and in a ``console`` block only the lines starting with ``$ `` are
commands (the rest is output). Some commands are the project's own
setup and are not re-run (:data:`NOT_RERUN`).
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from pathlib import Path

SHELL = {"sh", "bash", "console"}
PYTHON = {"python"}
FENCE = re.compile(r"^(\s*)(```+|~~~+)\s*([\w+-]*)\s*$")
SKIP = re.compile(r"<!--\s*doc-test:\s*skip\s*\((?P<reason>[^)]*)\)\s*-->")
FILE = re.compile(r"<!--\s*doc-test:\s*file\s+(?P<name>\S+)\s*-->")

#: commands the test does not run, each with the reason it reports: they set up or test the
#: project itself (the test runs inside ``make test``, with ``.venv`` already set up)
NOT_RERUN = (
    (re.compile(r"^make\b"), "a make target (the test runs inside `make test`)"),
    (re.compile(r"^(\S*/)?pip3? install\b|^python3? -m pip install\b"), "installs packages"),
    (re.compile(r"^source \.venv/bin/activate$"),
     "activates .venv (the test puts hystctl on PATH)"),
    (re.compile(r"^git\b"), "a git command on the project's own history"),
)


@dataclass
class Command:
    line: int  # 1-based line of the command's first line in the page
    text: str  # the command, continuation lines joined


@dataclass
class Block:
    page: str  # the page, relative to the repository root
    line: int  # 1-based line of the opening fence
    lang: str
    source: str  # the block's text (between the fences)
    skip: str | None = None  # the reason of a `doc-test: skip` mark
    file: str | None = None  # a block the reader saves: `<!-- doc-test: file NAME -->`
    commands: list[Command] = field(default_factory=list)  # shell blocks only

    def where(self, line: int | None = None) -> str:
        return f"{self.page}:{line or self.line}"


def strip_comment(line: str) -> str:
    """``line`` without a trailing ``#`` comment (a ``#`` outside quotes, after a blank)."""
    quote = None
    for i, ch in enumerate(line):
        if quote:
            if ch == quote:
                quote = None
        elif ch in "'\"":
            quote = ch
        elif ch == "#" and (i == 0 or line[i - 1].isspace()):
            return line[:i].rstrip()
    return line.rstrip()


def shell_commands(lines: list[str], first_line: int, console: bool) -> list[Command]:
    """The commands of a shell block's ``lines`` (the first at page line ``first_line``)."""
    out: list[Command] = []
    pending: list[str] = []
    start = first_line
    for i, raw in enumerate(lines):
        text = raw.strip()
        if not pending:
            if console:
                if not text.startswith("$ "):
                    continue
                text = text[2:]
            start = first_line + i
        text = strip_comment(text)
        if text.endswith("\\"):
            pending.append(text[:-1].strip())
            continue
        pending.append(text)
        command = " ".join(p for p in pending if p)
        pending = []
        if command:
            out.append(Command(start, command))
    if pending:
        out.append(Command(start, " ".join(pending)))
    return out


def blocks(root: Path, page: str) -> list[Block]:
    """The runnable blocks of ``root / page``, in document order."""
    lines = (root / page).read_text(encoding="utf-8").splitlines()
    found: list[Block] = []
    i = 0
    while i < len(lines):
        m = FENCE.match(lines[i])
        if not m:
            i += 1
            continue
        fence, lang = m.group(2), m.group(3).lower()
        j = i + 1
        while j < len(lines) and not lines[j].strip().startswith(fence):
            j += 1
        mark = _mark(lines, i)
        saved = FILE.search(mark) if mark else None
        if saved:
            body = lines[i + 1:j]
            found.append(Block(page, i + 1, lang, "\n".join(body) + "\n",
                               file=saved.group("name")))
        elif lang in SHELL | PYTHON:
            body = lines[i + 1:j]
            indent = len(m.group(1))
            body = [b[indent:] if b[:indent].isspace() else b for b in body]
            block = Block(page, i + 1, lang, "\n".join(body) + "\n", skip=_skip(mark))
            if lang in SHELL:
                block.commands = shell_commands(body, i + 2, console=lang == "console")
            found.append(block)
        i = j + 1
    return found


def _mark(lines: list[str], fence: int) -> str | None:
    """The line just before line index ``fence`` (blank lines passed over), or None."""
    k = fence - 1
    while k >= 0 and not lines[k].strip():
        k -= 1
    # a mark is a line of its own: the comment quoted in a sentence is not one
    return lines[k] if k >= 0 and lines[k].strip().startswith("<!--") else None


def _skip(mark: str | None) -> str | None:
    """The reason of a ``doc-test: skip`` comment ``mark``, or None."""
    m = SKIP.search(mark) if mark else None
    return (m.group("reason").strip() or "no reason given") if m else None


def not_rerun(command: str) -> str | None:
    """Why ``command`` is not re-run by the test, or None."""
    for pattern, reason in NOT_RERUN:
        if pattern.search(command):
            return reason
    return None
