"""Every code block of the README, the docs and the study READMEs is checked, so no snippet can rot.

- ```python blocks run, each in a fresh interpreter from the repository root, each distinct block once. One
  whose first line is `# needs: PACKAGE` is skipped, saying so, where that optional package is not installed.
  The custom-environment block (after `<!-- custom-env -->`) runs in studies/tests/test_readme.py instead,
  which also checks what it computes.
- ```bash blocks: every command is parsed by the program it names, with that program's own argument parser
  and config checks (`jaxplan train` builds its TrainConfig), without running it (most are hours long):
  `jaxplan X`, `python -m jaxplan.X`, `python -m studies...`, `make TARGET` (a target of the Makefile of the
  repository or of the document's study), `pip install`, `cd`, activating a venv, and the lines of a SLURM
  script. Any other line fails the test, so a block cannot hold what nothing checks.
- ```make blocks (a study's record of its old steps): every `-m MODULE` they run must exist.
- ```text and ```bibtex blocks are prose, not code.
"""

import importlib
import importlib.util
import pathlib
import re
import shlex
import subprocess
import sys

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[1]
DOCUMENTS = sorted([ROOT / "README.md", *(ROOT / "docs").glob("*.md"), *(ROOT / "studies").glob("**/README.md")])
FENCE = re.compile(r"^```(\w*)\n(.*?)^```$", re.S | re.M)
PACKAGES = {"stable-baselines3": "stable_baselines3", "rejax": "rejax", "gymnasium": "gymnasium", "gymnax": "gymnax"}


def blocks(language: str, distinct: bool = False) -> list[tuple[str, int, str]]:
    """(document, block number, code) of every block in `language` (only each code's first place if `distinct`)."""
    found, seen = [], set()
    for document in DOCUMENTS:
        text = document.read_text()
        for number, match in enumerate(FENCE.finditer(text)):
            if match[1] != language or (distinct and match[2] in seen):
                continue
            if distinct and text[:match.start()].rstrip().endswith("<!-- custom-env -->"):
                continue  # run and checked by studies/tests/test_readme.py
            seen.add(match[2])
            found.append((str(document.relative_to(ROOT)), number, match[2]))
    return found


def test_every_block_names_its_language():
    unnamed = [f"{d.relative_to(ROOT)} block {n}" for d in DOCUMENTS
               for n, m in enumerate(FENCE.finditer(d.read_text())) if m[1] not in ("python", "bash", "make", "text",
                                                                                   "bibtex")]
    assert unnamed == []
    assert len(blocks("python")) >= 4 and len(blocks("bash")) >= 8


@pytest.mark.slow
@pytest.mark.parametrize("document,number,code", blocks("python", distinct=True), ids=lambda v: str(v)[:40])
def test_python_block_runs(document, number, code):
    first = code.splitlines()[0]
    if first.startswith("# needs:"):
        package = first.removeprefix("# needs:").strip()
        if importlib.util.find_spec(PACKAGES.get(package, package)) is None:
            pytest.skip(f"{document} block {number} needs {package}, which is not installed")
    done = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, f"{document} block {number}:\n{done.stderr[-3000:]}"


def commands(code: str) -> list[str]:
    """The block's command lines: comments dropped, continuation lines joined."""
    lines, pending = [], ""
    for raw in code.splitlines():
        line = raw.split(" #")[0].rstrip() if not raw.lstrip().startswith("#") else ""
        if line.endswith("\\"):
            pending += line[:-1] + " "
            continue
        if (pending + line).strip():
            lines.append((pending + line).strip())
        pending = ""
    return lines


def study_targets(document: str) -> set[str]:
    targets = set()
    for makefile in [ROOT / "Makefile", *((ROOT / document).parent.glob("Makefile"))]:
        targets |= set(re.findall(r"^([a-z][\w-]*):", makefile.read_text(), re.M))
    return targets


def check_program(module: str, args: list[str]) -> None:
    """Parse `args` with `module`'s own parser; for training, build the config they describe."""
    program = importlib.import_module(module)
    if "--help" in args or "-h" in args:
        return
    parser = getattr(program, "build_parser", None)
    if parser is None:
        assert hasattr(program, "main"), f"{module} is no program"
        return
    parsed = parser().parse_args(args)
    if module in ("jaxplan.cli.train", "jaxplan.cli.sweep") and not parsed.resume:
        from jaxplan.cli import train as train_cli

        train_cli.config_from_args(parsed)


def check_command(document: str, line: str) -> None:
    words = shlex.split(line)
    while words and re.fullmatch(r"[A-Z_]+=\S*", words[0]):  # VAR=value before a command
        words = words[1:]
    if words[:1] == ["srun"]:
        words = words[1:]
    head = words[0]
    if head == "jaxplan":
        if len(words) == 1 or words[1] in ("--help", "-h"):
            return
        check_program(f"jaxplan.cli.{words[1]}", words[2:])
    elif head == "python" and words[1] == "-m":
        module = words[2]
        if module.startswith("jaxplan.") and module.count(".") == 1:
            module = f"jaxplan.cli.{module.split('.')[1]}"
        check_program(module, words[3:])
    elif head == "make":
        missing = [t for t in words[1:] if "=" not in t and t not in study_targets(document)]
        assert missing == [], f"make {missing}: no such target"
    elif head in ("pip", "cd", ".", "source") or line.startswith(("#!/bin/bash", "#SBATCH")):
        return
    else:
        raise AssertionError(f"a shell line nothing checks: {line!r}")


@pytest.mark.parametrize("document,number,code", blocks("bash"), ids=lambda v: str(v)[:40])
def test_shell_block_commands_parse(document, number, code, monkeypatch):
    monkeypatch.chdir(ROOT)
    for line in commands(code):
        try:
            check_command(document, line)
        except SystemExit as error:
            raise AssertionError(f"{document} block {number}: {line!r} is refused by its parser") from error


@pytest.mark.parametrize("document,number,code", blocks("make"), ids=lambda v: str(v)[:40])
def test_make_block_modules_exist(document, number, code):
    modules = re.findall(r"-m ([\w.]+)", code)
    assert modules
    assert [m for m in modules if importlib.util.find_spec(m) is None] == []


def test_the_checker_refuses_a_wrong_command():
    with pytest.raises(SystemExit):
        check_command("README.md", "jaxplan train --no-such-flag 3")
    with pytest.raises(AssertionError, match="no such target"):
        check_command("README.md", "make train-everything")
    with pytest.raises(AssertionError, match="nothing checks"):
        check_command("README.md", "rm -rf /")


def test_every_relative_link_of_the_docs_resolves():
    broken = []
    for document in DOCUMENTS:
        for link in re.findall(r"\]\(([^)#\s]+)(?:#[^)]*)?\)", document.read_text()):
            if not link.startswith(("http://", "https://", "mailto:")) and \
                    not (document.parent / link).resolve().exists():
                broken.append(f"{document.relative_to(ROOT)}: {link}")
    assert broken == []
