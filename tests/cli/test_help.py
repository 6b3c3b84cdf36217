"""Every command has --help, and the units in help texts survive rendering."""

from __future__ import annotations

import pytest

from tests.conftest import run_cli

pytestmark = pytest.mark.smoke

COMMANDS = ("reproduce", "mpc-step", "simulate", "synth", "verify", "wordlength", "codegen",
            "step", "prove", "plant show", "qp export")


def test_every_command_module_is_listed() -> None:
    from sbw_design.cli.app import app

    names = {c.name for c in app.registered_commands} | {g.name for g in app.registered_groups}
    assert {c.split()[0] for c in COMMANDS} <= names


@pytest.mark.parametrize("cmd", COMMANDS)
def test_help(cmd: str) -> None:
    r = run_cli(*cmd.split(), "--help")
    assert r.returncode == 0, r.stderr
    assert "Usage:" in r.stdout and "--help" in r.stdout


def test_units_in_help_are_not_eaten() -> None:
    """'[s]' would be swallowed as rich markup; the CLI renders help as plain text."""
    r = run_cli("simulate", "--help")
    assert "Sampling period [s]" in r.stdout
