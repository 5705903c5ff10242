"""docs/formats.md §3: every subcommand exists and has --help; no subcommand is a usage error."""

import subprocess
import sys

import pytest

from antiswing.cli import main

SUBCOMMANDS = ("up", "daemon", "console", "board-emulator", "simulate", "paper", "model",
               "identify")


def test_top_level_help_lists_every_contract_subcommand():
    result = subprocess.run([sys.executable, "-m", "antiswing.cli", "--help"],
                            capture_output=True, text=True, timeout=60)
    assert result.returncode == 0
    for name in SUBCOMMANDS:
        assert f"    {name}" in result.stdout, name


@pytest.mark.parametrize("name", SUBCOMMANDS)
def test_every_subcommand_has_help(name, capsys):
    with pytest.raises(SystemExit) as info:
        main([name, "--help"])
    assert info.value.code == 0
    assert "usage: antiswing " + name in capsys.readouterr().out


def test_no_subcommand_is_a_usage_error(capsys):
    assert main([]) == 2
    with pytest.raises(SystemExit) as info:
        main(["fly"])
    assert info.value.code == 2
