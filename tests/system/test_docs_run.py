"""Every documented command runs as shown, on the shipped data, in order.

The pages: README.md, docs/*.md, experiments/README.md, examples/README.md and
examples/*/README.md. Their ``sh``/``bash``/``console`` and ``python`` blocks
(``support.docblocks``) run in a temporary copy of the shipped files (``data/``,
``experiments/``, ``examples/`` and the specs of ``docs/``), with that copy as the working
directory, ``hystctl`` on ``PATH`` as the project's installed script and ``.venv`` linked to
the project's, exactly as a newcomer types them after ``make setup``. One test per page runs
its blocks in document order (a block marked ``<!-- doc-test: file NAME -->``, a spec the
reader copies, is saved as NAME), so a command may use what an earlier one wrote; a failure names
the page, the line and the command, with its output.

Not run, and reported:

* a block marked ``<!-- doc-test: skip (REASON) -->`` (a serial device, a cluster, a long
  build): one skipped test per block, with the reason (``pytest -ra`` lists them);
* the commands that set up or test the project itself (``support.docblocks.NOT_RERUN``:
  ``make ...``, ``pip install``, ``source .venv/bin/activate``, ``git ...``): this test runs
  inside ``make test``, with ``.venv`` set up.

Figures are off (``HYSTCTL_NO_FIGURES=1``, tests/conftest.py), so ``--no-figures`` need not be
typed; matplotlib draws without a display (``MPLBACKEND=Agg``).
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import pytest
from support.docblocks import Block, blocks, not_rerun

ROOT = Path(__file__).resolve().parents[2]
#: seconds one documented command may take (the whole test is budgeted at about a minute)
COMMAND_S = 120.0


def _pages() -> list[str]:
    pages = ["README.md"]
    pages += sorted(p.relative_to(ROOT).as_posix() for p in (ROOT / "docs").glob("*.md"))
    pages += ["experiments/README.md", "examples/README.md"]
    pages += sorted(p.relative_to(ROOT).as_posix() for p in (ROOT / "examples").glob("*/README.md"))
    return [p for p in pages if (ROOT / p).exists()]


PAGES = _pages()
RUNNABLE = [p for p in PAGES if any(b.skip is None for b in blocks(ROOT, p))]
SKIPPED = [b for p in PAGES for b in blocks(ROOT, p) if b.skip is not None]


@pytest.fixture()
def shipped(tmp_path: Path, hystctl_exe: Path) -> tuple[Path, dict]:
    """A copy of the shipped files in ``tmp_path``, and the environment the commands run in."""
    for folder in ("data", "experiments", "examples"):
        shutil.copytree(ROOT / folder, tmp_path / folder,
                        ignore=shutil.ignore_patterns("__pycache__", "*.pyc"))
    (tmp_path / "docs").mkdir()
    for spec in (ROOT / "docs").glob("*.yaml"):
        shutil.copy2(spec, tmp_path / "docs" / spec.name)
    (tmp_path / ".venv").symlink_to(hystctl_exe.parent.parent)
    env = dict(os.environ)
    env["PATH"] = f"{hystctl_exe.parent}{os.pathsep}{env.get('PATH', '')}"
    env["MPLBACKEND"] = "Agg"
    env["HYSTCTL_NO_FIGURES"] = "1"
    return tmp_path, env


def _run(argv: list[str], block: Block, line: int, shown: str, cwd: Path, env: dict) -> None:
    start = time.perf_counter()
    try:
        res = subprocess.run(argv, cwd=cwd, env=env, capture_output=True, text=True,
                             timeout=COMMAND_S, stdin=subprocess.DEVNULL)
    except subprocess.TimeoutExpired:
        pytest.fail(f"{block.where(line)}: `{shown}` took more than {COMMAND_S:.0f} s",
                    pytrace=False)
    if res.returncode != 0:
        pytest.fail(f"{block.where(line)}: `{shown}` exited with {res.returncode}\n"
                    f"--- stdout\n{res.stdout[-3000:]}\n--- stderr\n{res.stderr[-3000:]}",
                    pytrace=False)
    # shown with `pytest -s`: where the page's time goes
    print(f"{time.perf_counter() - start:6.1f} s  {block.where(line)}: {shown[:90]}")


@pytest.mark.parametrize("page", RUNNABLE)
def test_page_runs(page: str, shipped) -> None:
    cwd, env = shipped
    for n, block in enumerate(blocks(ROOT, page)):
        if block.skip is not None:
            continue  # test_marked_block_is_reported
        if block.file is not None:  # the page says: save this block as FILE
            (cwd / block.file).parent.mkdir(parents=True, exist_ok=True)
            (cwd / block.file).write_text(block.source, encoding="utf-8")
            continue
        if block.lang == "python":
            script = cwd / f".doc-block-{n}.py"
            script.write_text(block.source, encoding="utf-8")
            first = block.source.strip().splitlines()[0] if block.source.strip() else ""
            _run([sys.executable, str(script)], block, block.line + 1,
                 f"python block starting `{first}`", cwd, env)
            continue
        for command in block.commands:
            if not_rerun(command.text):
                continue
            _run(["bash", "-c", command.text], block, command.line, command.text, cwd, env)


@pytest.mark.parametrize("block", SKIPPED, ids=[b.where() for b in SKIPPED])
def test_marked_block_is_reported(block: Block) -> None:
    pytest.skip(f"{block.where()}: {block.skip}")


def test_every_page_is_found() -> None:
    # the tour and the examples must be among the pages, with runnable blocks
    assert "README.md" in RUNNABLE
    assert any(p.startswith("examples/") for p in RUNNABLE)


def test_blocks_are_cut_as_a_reader_reads_them(tmp_path: Path) -> None:
    # continuations joined, comments outside quotes dropped, console output left out, the marks
    # read from the line before the fence (blank lines between)
    (tmp_path / "page.md").write_text(
        "text\n"
        "a sentence quoting `<!-- doc-test: skip (reason) -->`:\n"
        "```sh\n"
        "hystctl identify --data a.csv \\\n"
        "    --output 'Y(2)' --out m.yaml   # the model\n"
        "# a comment line\n"
        "make test\n"
        "```\n"
        "<!-- doc-test: skip (needs a serial device) -->\n"
        "\n"
        "```bash\n"
        "hystctl track rig.yaml\n"
        "```\n"
        "<!-- doc-test: file spec.yaml -->\n"
        "```yaml\n"
        "experiment: x\n"
        "```\n"
        "```console\n"
        "$ hystctl --help\n"
        "Usage: hystctl\n"
        "```\n"
        "```python\n"
        "print('#1')\n"
        "```\n"
        "```yaml\n"
        "not: run\n"
        "```\n", encoding="utf-8")
    found = blocks(tmp_path, "page.md")
    assert [(b.lang, b.line, b.skip, b.file) for b in found] == [
        ("sh", 3, None, None), ("bash", 11, "needs a serial device", None),
        ("yaml", 15, None, "spec.yaml"), ("console", 18, None, None), ("python", 22, None, None)]
    first = found[0].commands
    assert [(c.line, c.text) for c in first] == [
        (4, "hystctl identify --data a.csv --output 'Y(2)' --out m.yaml"), (7, "make test")]
    assert not_rerun(first[1].text) and not not_rerun(first[0].text)
    assert [c.text for c in found[3].commands] == ["hystctl --help"]
    assert found[2].source == "experiment: x\n" and found[4].source == "print('#1')\n"
