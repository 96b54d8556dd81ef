"""Every fenced code block of README.md and docs/*.md is run, so that an example cannot rot.

Conventions (the same for every manual; a block that follows none of them fails the test):

* ```python      executed in order with the file's earlier Python blocks (one namespace per
                 file), in a temporary working directory.  A block whose first line starts
                 with ``>>>`` is a doctest: its printed results are compared (ELLIPSIS and
                 NORMALIZE_WHITESPACE on).
* ```console     (or bash, sh, shell) lines starting with ``$ `` are commands, run in the
                 same temporary directory; the other lines are their output, not checked.
                 ``$ hcs-tracer ...`` runs ``sys.executable -m hcs_tracer.cli ...``,
                 ``$ python SCRIPT ...`` runs ``sys.executable SCRIPT ...``, ``$ make ...``
                 runs make in the repository root.
                 A command must exit with status 0, or with N if its line ends in
                 ``# exit N``; it must never print a traceback.  A trailing backslash
                 continues a command on the next line.  No pipes or redirections.
* ```text        output or a listing: not run, and it must hold no ``$ `` command line.
* any other language (toml, json, ...) must carry a marker on the line before its fence:
      <!-- file: NAME -->         the block is written to NAME in the temporary directory
                                  (a config that a later command reads);
      <!-- not-run: REASON -->    the block is shown only (say why).
  ``<!-- not-run: REASON -->`` may also mark a python or console block that must not run
  (e.g. ``make test`` itself, or a script that rewrites the committed results).
* <!-- slow -->  on the line before a fence: the block is expensive and runs only in the
                 slow test (``make validate``); the fast test skips it, so no fast block may
                 depend on it.
* A fence without a language fails: say ``text`` for output, ``console`` for commands.

Each manual's blocks run in document order, so a block may use files or names made by the
blocks before it. The temporary directory holds copies of ``benchmarks/``, ``validation/`` and
``docs/``, so paths such as ``validation/table1.py`` or ``docs/images/x.png`` work as written
and nothing an example writes reaches the repository (the packages are imported from ``src``).  The fast examples of all manuals together take well under a minute of CPU.
"""

from __future__ import annotations

import doctest
import os
import re
import shlex
import shutil
import subprocess
import sys
from dataclasses import dataclass, field
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
MANUALS = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]

PYTHON_LANGS = {"python", "py"}
SHELL_LANGS = {"console", "bash", "sh", "shell"}
OUTPUT_LANGS = {"text"}
FENCE = re.compile(r"^(?P<indent>\s*)(?P<fence>`{3,}|~{3,})\s*(?P<lang>[\w+-]*)\s*$")
MARKER = re.compile(r"^\s*<!--\s*(?P<kind>slow|not-run|file)\s*(?::\s*(?P<arg>.*?))?\s*-->\s*$")
EXIT_COMMENT = re.compile(r"#\s*exit\s+(?P<status>\d+)\s*$")
PROGRAMS = ("hcs-tracer", "python", "python3", ".venv/bin/python", "make")
COPIED_DIRS = ("benchmarks", "validation", "docs")


@dataclass
class Command:
    line: int
    text: str
    argv: list
    exit_status: int = 0


@dataclass
class Block:
    path: str
    line: int                  # line of the opening fence (1-based)
    lang: str
    text: str
    kind: str                  # python | doctest | commands | file | output | not-run
    slow: bool = False
    file_name: str | None = None
    commands: list = field(default_factory=list)


def _commands(body_lines, first_line, errors, where):
    """The ``$ `` command lines of a shell block, continuation lines joined."""
    commands, i = [], 0
    while i < len(body_lines):
        raw = body_lines[i]
        if not raw.startswith("$ "):
            i += 1
            continue
        start, text = first_line + i, raw[2:]
        while text.rstrip().endswith("\\") and i + 1 < len(body_lines):
            i += 1
            text = text.rstrip()[:-1] + " " + body_lines[i].strip()
        i += 1
        status = EXIT_COMMENT.search(text)
        try:
            argv = shlex.split(text, comments=True)
        except ValueError as exc:
            errors.append(f"{where}:{start}: cannot parse the command ({exc})")
            continue
        if not argv or argv[0] not in PROGRAMS:
            errors.append(f"{where}:{start}: '{text.strip()}' is not a command this test runs "
                          f"(start with one of {', '.join(PROGRAMS)}), or mark the block "
                          "<!-- not-run: REASON -->")
            continue
        if any(tok in ("|", "||", "&&", ";", ">", ">>", "<", "2>", "&") for tok in argv):
            errors.append(f"{where}:{start}: no pipes or redirections in a run example")
            continue
        commands.append(Command(start, text.strip(), argv,
                                int(status.group("status")) if status else 0))
    return commands


def parse_blocks(text: str, where: str = "<text>"):
    """The fenced blocks of a Markdown text and the convention errors found, as (blocks, errors)."""
    lines = text.splitlines()
    blocks, errors, i = [], [], 0
    while i < len(lines):
        m = FENCE.match(lines[i])
        if not m:
            i += 1
            continue
        fence, lang, start = m.group("fence"), m.group("lang").lower(), i + 1
        indent = len(m.group("indent"))
        j = i + 1
        while j < len(lines) and not (lines[j].strip().startswith(fence[0] * len(fence))
                                      and lines[j].strip().strip(fence[0]) == ""):
            j += 1
        if j == len(lines):
            errors.append(f"{where}:{start}: fence never closed")
            break
        body_lines = [ln[indent:] if ln[:indent].strip() == "" else ln for ln in lines[i + 1:j]]
        body = "\n".join(body_lines) + "\n"
        marker = MARKER.match(lines[i - 1]) if i > 0 else None
        kind_of_marker = marker.group("kind") if marker else None
        arg = (marker.group("arg") or "").strip() if marker else ""
        block = Block(where, start, lang, body, kind="?", slow=kind_of_marker == "slow")
        i = j + 1
        if kind_of_marker == "not-run":
            if not arg:
                errors.append(f"{where}:{start}: <!-- not-run: REASON --> needs a reason")
            block.kind = "not-run"
        elif kind_of_marker == "file":
            if not arg or "/" in arg or arg.startswith("."):
                errors.append(f"{where}:{start}: <!-- file: NAME --> needs a plain file name")
            block.kind, block.file_name = "file", arg
        elif not lang:
            errors.append(f"{where}:{start}: a fence needs a language: text (output), console "
                          "(commands), python, or a marker")
            continue
        elif lang in PYTHON_LANGS:
            first = next((ln for ln in body_lines if ln.strip()), "")
            block.kind = "doctest" if first.lstrip().startswith(">>>") else "python"
        elif lang in SHELL_LANGS:
            block.kind = "commands"
            block.commands = _commands(body_lines, start + 1, errors, where)
            if not any(ln.startswith("$ ") for ln in body_lines):
                errors.append(f"{where}:{start}: a {lang} block without '$ ' command lines: use "
                              "text for output, or mark it <!-- not-run: REASON -->")
        elif lang in OUTPUT_LANGS:
            block.kind = "output"
            if any(ln.startswith("$ ") for ln in body_lines):
                errors.append(f"{where}:{start}: a text block holds a '$ ' command: use console")
        else:
            errors.append(f"{where}:{start}: a {lang} block needs <!-- file: NAME --> or "
                          "<!-- not-run: REASON --> on the line before its fence")
            continue
        blocks.append(block)
    return blocks, errors


def _environment():
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join(filter(None, [str(ROOT / "src"), env.get("PYTHONPATH")]))
    env["MPLBACKEND"] = "Agg"
    return env


def _argv(cmd: Command):
    prog, rest = cmd.argv[0], cmd.argv[1:]
    if prog == "hcs-tracer":
        return [sys.executable, "-m", "hcs_tracer.cli", *rest], None
    if prog == "make":
        return ["make", *rest], ROOT
    return [sys.executable, *rest], None


def scratch_copy(workdir: Path):
    """Copies of the repository's script and data folders in ``workdir``, so that an example
    reads ``validation/...`` or ``benchmarks/results/...`` as written and anything it writes
    lands in the copy, never in the repository (the packages come from ``src`` itself)."""
    skip = shutil.ignore_patterns("__pycache__", "stores", "*.h5", "*.h5md", "*.sweep")
    for name in COPIED_DIRS:
        if (ROOT / name).is_dir():
            shutil.copytree(ROOT / name, workdir / name, ignore=skip)


def _tail(text, n=25):
    return "\n".join(text.splitlines()[-n:])


def run_block(block: Block, namespace: dict, workdir: Path):
    """Run one block in ``workdir``; fail the test with the block's place if it does not work."""
    here = f"{block.path}:{block.line}"
    if block.kind == "file":
        (workdir / block.file_name).write_text(block.text)
    elif block.kind == "python":
        exec(compile(block.text, here, "exec"), namespace)
    elif block.kind == "doctest":
        test = doctest.DocTestParser().get_doctest(block.text, namespace, here, block.path,
                                                    block.line)
        report = []
        runner = doctest.DocTestRunner(optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE)
        runner.run(test, out=report.append, clear_globs=False)
        if runner.failures:
            pytest.fail(f"doctest at {here} failed:\n" + "".join(report))
    elif block.kind == "commands":
        for cmd in block.commands:
            argv, cwd = _argv(cmd)
            proc = subprocess.run(argv, cwd=cwd or workdir, env=_environment(), text=True,
                                  capture_output=True, timeout=1800)
            where = f"{block.path}:{cmd.line}: $ {cmd.text}"
            if proc.returncode != cmd.exit_status:
                pytest.fail(f"{where}\nexit status {proc.returncode}, expected {cmd.exit_status}"
                            f"\n--- stdout\n{_tail(proc.stdout)}\n--- stderr\n{_tail(proc.stderr)}")
            if "Traceback (most recent call last)" in proc.stderr:
                pytest.fail(f"{where}\nprinted a traceback:\n{_tail(proc.stderr)}")


def run_manual(path: Path, tmp_path: Path, monkeypatch, *, include_slow: bool):
    blocks, errors = parse_blocks(path.read_text(), str(path.relative_to(ROOT)))
    assert not errors, "\n".join(errors)
    scratch_copy(tmp_path)
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("MPLBACKEND", "Agg")
    namespace = {"__name__": "__docs__"}
    ran = 0
    for block in blocks:
        if block.kind in ("output", "not-run") or (block.slow and not include_slow):
            continue
        run_block(block, namespace, tmp_path)
        ran += 1
    return ran


def _slow_manuals():
    return [p for p in MANUALS if any(b.slow for b in parse_blocks(p.read_text())[0])]


def _ids(paths):
    return [str(p.relative_to(ROOT)) for p in paths]


def test_every_block_follows_a_convention():
    errors = []
    for path in MANUALS:
        errors += parse_blocks(path.read_text(), str(path.relative_to(ROOT)))[1]
    assert not errors, "\n".join(errors)


@pytest.mark.parametrize("path", MANUALS, ids=_ids(MANUALS))
def test_examples_run(path, tmp_path, monkeypatch):
    run_manual(path, tmp_path, monkeypatch, include_slow=False)


@pytest.mark.slow
@pytest.mark.parametrize("path", _slow_manuals(), ids=_ids(_slow_manuals()))
def test_slow_examples_run(path, tmp_path, monkeypatch):
    run_manual(path, tmp_path, monkeypatch, include_slow=True)


SAMPLE = """\
```python
x = 1
```
<!-- file: cfg.toml -->
```toml
a = 1
```
```toml
b = 2
```
```
bare
```
<!-- slow -->
```console
$ hcs-tracer dsmc --alpha 0.8 \\
      --replicas 2   # exit 2
output line
$ ls -l
```
```text
$ hcs-tracer theory --alpha 1
```
<!-- not-run: shown only -->
```console
$ make test
```
```python
>>> 1 + 1
2
```
"""


def test_the_conventions_are_enforced():
    blocks, errors = parse_blocks(SAMPLE, "sample")
    assert [b.kind for b in blocks] == ["python", "file", "commands", "output", "not-run",
                                        "doctest"]
    assert blocks[1].file_name == "cfg.toml" and blocks[1].text == "a = 1\n"
    commands = blocks[2]
    assert commands.slow and len(commands.commands) == 1
    assert commands.commands[0].argv == ["hcs-tracer", "dsmc", "--alpha", "0.8", "--replicas", "2"]
    assert commands.commands[0].exit_status == 2 and commands.commands[0].line == 16
    joined = "\n".join(errors)
    assert len(errors) == 4, joined
    assert "sample:8: a toml block needs" in joined          # unmarked data block
    assert "sample:11: a fence needs a language" in joined   # bare fence
    assert "'ls -l' is not a command this test runs" in joined
    assert "sample:21: a text block holds a '$ ' command" in joined


def test_a_failing_example_fails(tmp_path, monkeypatch):
    blocks, errors = parse_blocks("```console\n$ hcs-tracer theory --alpha 1.5\n```\n", "bad")
    assert not errors
    monkeypatch.chdir(tmp_path)
    with pytest.raises(pytest.fail.Exception, match="exit status 2, expected 0"):
        run_block(blocks[0], {}, tmp_path)
    blocks, _ = parse_blocks("```python\n>>> 1 + 1\n3\n```\n", "bad")
    with pytest.raises(pytest.fail.Exception, match="doctest at bad:1 failed"):
        run_block(blocks[0], {}, tmp_path)
