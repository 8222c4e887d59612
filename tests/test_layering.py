"""The package's rooms import downward only: a module reads its own room and the rooms below it, never above."""

import ast
import pathlib

import pytest

PACKAGE = pathlib.Path(__file__).resolve().parents[1] / "jaxplan"
ROOMS = ("world", "compat", "evaluation", "agents", "training", "deploy", "cli")
"""Bottom to top, as the package's docstring lists them."""
BASE = ("provenance", "pytree")  # import nothing of jaxplan: every room may use them
COMMANDS = ("train", "evaluate", "sweep", "export", "plot", "__main__")  # `python -m jaxplan.X`: the command line


def rank(module: str) -> int:
    """A dotted jaxplan module's height: base 0, then the rooms from 1, the `python -m` entry points on top."""
    parts = module.split(".")
    if parts == ["jaxplan"]:
        return 0  # the package itself: only its world and compat are eager, checked apart below
    top = parts[1]
    if top in BASE:
        return 0
    if top in ROOMS:
        return 1 + ROOMS.index(top)
    if top in COMMANDS:
        return 1 + len(ROOMS)
    raise AssertionError(f"{module} is in no room: add it to one ({', '.join(ROOMS)})")


def imported(path: pathlib.Path, module: str) -> list[tuple[int, str]]:
    """(line, jaxplan module) for every import of the file, the late ones inside functions too."""
    found = []
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            found += [(node.lineno, a.name) for a in node.names if a.name.split(".")[0] == "jaxplan"]
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0 and \
                node.module.split(".")[0] == "jaxplan":
            # `from jaxplan.training import checkpoint` reads jaxplan.training.checkpoint: its room is training
            for alias in node.names:
                if node.module != "jaxplan":
                    found.append((node.lineno, node.module))
                elif alias.name in BASE + ROOMS + COMMANDS:
                    found.append((node.lineno, f"jaxplan.{alias.name}"))
                else:  # one of the package's own names (`__version__`, `make`, ...)
                    found.append((node.lineno, "jaxplan"))
    return found


def module_name(path: pathlib.Path) -> str:
    relative = path.relative_to(PACKAGE.parent).with_suffix("")
    parts = list(relative.parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def violations(files: list[pathlib.Path]) -> list[str]:
    found = []
    for path in files:
        module = module_name(path)
        if module == "jaxplan":
            continue
        for line, target in imported(path, module):
            if target == "jaxplan":  # the package's names, lazy ones among them: the command line's business
                if rank(module) < rank("jaxplan.cli"):
                    found.append(f"{path.name}:{line} {module} imports the whole package")
                continue
            if rank(target) > rank(module):
                found.append(f"{path.relative_to(PACKAGE.parent)}:{line} {module} imports {target}, a room above it")
    return found


def test_every_module_imports_only_its_room_and_those_below():
    files = sorted(PACKAGE.rglob("*.py"))
    assert len(files) > 40
    assert violations(files) == []


def test_the_package_imports_only_the_world_and_its_names_eagerly():
    tree = ast.parse((PACKAGE / "__init__.py").read_text())
    eager = [node.module for node in tree.body if isinstance(node, ast.ImportFrom) and node.module
             and node.module.startswith("jaxplan")]
    assert eager and all(m.startswith(("jaxplan.world", "jaxplan.compat.by_name")) for m in eager), eager


def test_the_check_finds_an_upward_import(tmp_path):
    """The checker is not blind: a world module importing the trainer is reported."""
    room = tmp_path / "jaxplan" / "world"
    room.mkdir(parents=True)
    bad = room / "bad.py"
    bad.write_text("def f():\n    from jaxplan.training import loop\n    return loop\n")
    global PACKAGE
    saved, PACKAGE = PACKAGE, tmp_path / "jaxplan"
    try:
        assert violations([bad]) == ["jaxplan/world/bad.py:2 jaxplan.world.bad imports jaxplan.training, "
                                     "a room above it"]
    finally:
        PACKAGE = saved


@pytest.mark.parametrize("name", ["jaxplan.world.render", "jaxplan.cli.train", "jaxplan.provenance", "jaxplan.train"])
def test_rank_orders_the_rooms(name):
    assert rank("jaxplan.world.render") < rank("jaxplan.agents.dqn") < rank("jaxplan.cli.train") <= rank(
        "jaxplan.train")
    assert rank(name) >= rank("jaxplan.provenance")


def test_every_room_is_a_package_so_an_install_ships_it():
    """setuptools' find_packages skips a folder without __init__.py: a non-editable install would lack it."""
    folders = {path.parent for path in PACKAGE.rglob("*.py")}
    assert [str(f.relative_to(PACKAGE.parent)) for f in folders if not (f / "__init__.py").exists()] == []
    assert {f.name for f in folders} >= set(ROOMS)
