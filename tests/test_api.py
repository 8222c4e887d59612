"""The public surface: what `import jaxplan` and `help(jaxplan)` show a new user."""

import importlib
import os
import pkgutil
import pydoc

import jaxplan


def test_every_exported_name_resolves_and_help_lists_the_trainer_side():
    for name in jaxplan.__all__:
        assert getattr(jaxplan, name) is not None, name
    assert jaxplan.make_train is importlib.import_module("jaxplan.agents").make_train
    assert jaxplan.TrainConfig is importlib.import_module("jaxplan.agents.config").TrainConfig
    text = pydoc.render_doc(jaxplan)
    for name in ("TrainConfig", "make_train", "make_replay_buffer", "QNetwork", "planners", "rollout", "compat"):
        assert name in text, name
    assert set(jaxplan.__all__) <= set(dir(jaxplan))


def test_every_module_has_a_docstring_and_the_package_is_typed():
    package = os.path.dirname(jaxplan.__file__)
    undocumented = []
    for info in pkgutil.walk_packages([package], prefix="jaxplan."):
        module = importlib.import_module(info.name)
        if not (module.__doc__ or "").strip():
            undocumented.append(info.name)
    assert undocumented == []
    assert os.path.isfile(os.path.join(package, "py.typed"))


def test_the_config_is_a_leaf_that_imports_nothing_of_the_project():
    # Late imports inside functions count too: the whole module's syntax tree is searched.
    import ast

    with open(importlib.import_module("jaxplan.agents.config").__file__) as f:
        tree = ast.parse(f.read())
    imported = [alias.name for node in ast.walk(tree) if isinstance(node, ast.Import) for alias in node.names]
    imported += [node.module or "" for node in ast.walk(tree) if isinstance(node, ast.ImportFrom)]
    assert imported and not [name for name in imported if name.split(".")[0] == "jaxplan"], imported
