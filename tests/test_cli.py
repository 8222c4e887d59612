"""One command: `jaxplan COMMAND`, installed by the package, and every `python -m jaxplan.X` form still runs."""

import os
import subprocess
import sys

import pytest

from jaxplan import cli
from jaxplan.cli import common

BIN = os.path.dirname(sys.executable)


def test_help_lists_every_subcommand(capsys):
    assert cli.main(["--help"]) == 0
    said = capsys.readouterr().out
    for command in ("train", "evaluate", "sweep", "export", "plot"):
        assert f"  {command} " in said


def test_an_unknown_command_is_one_line_and_exit_2(capsys):
    assert cli.main(["trian"]) == 2
    err = capsys.readouterr().err
    assert err == "error: unknown command 'trian'; choose from train, evaluate, sweep, export, plot\n"


def test_a_subcommand_gets_the_rest_of_the_arguments(capsys):
    assert cli.main(["evaluate", "--policy", "velocity_obstacle", "--episodes", "0"]) == 2
    assert capsys.readouterr().err == "error: --episodes must be >= 1, got 0\n"


def test_the_installed_console_script_and_python_m_forms_answer():
    script = os.path.join(BIN, "jaxplan")
    assert os.path.isfile(script), "the jaxplan console script is not installed (pip install -e .)"
    done = subprocess.run([script, "--help"], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0 and "commands:" in done.stdout
    # The other `python -m jaxplan.X` forms are parsed in-process by tests/test_docs_code.py.
    for form in (["-m", "jaxplan", "--version"], ["-m", "jaxplan.train", "--help"]):
        done = subprocess.run([sys.executable, *form], capture_output=True, text=True, timeout=120)
        assert done.returncode == 0 and done.stdout, (form, done.stderr)


@pytest.mark.parametrize("text,expected", [("0", 0), ("12", 12), ("chosen", "chosen"), ("ensemble", "ensemble"),
                                           ("all", "all")])
def test_the_member_flag_is_one_parser_for_every_program(text, expected):
    assert common.member(text) == expected


@pytest.mark.parametrize("text", ["-1", "best", "1.5"])
def test_the_member_flag_refuses_what_is_no_member(text):
    with pytest.raises(Exception, match="an integer >= 0 or one of all, ensemble, chosen"):
        common.member(text)


def test_one_line_errors_turns_a_users_error_into_exit_2(capsys):
    @common.one_line_errors
    def main():
        raise ValueError("TrainConfig.gamma must be in (0, 1], got 2.0\nmore detail")

    assert main() == 2
    assert capsys.readouterr().err == "error: TrainConfig.gamma must be in (0, 1], got 2.0\n"


def test_every_preset_is_described_and_none_names_a_file():
    from jaxplan.agents.presets import DESCRIPTIONS, PRESETS

    assert list(DESCRIPTIONS) == list(PRESETS)
    assert all(not preset.get("init_params") for preset in PRESETS.values())
