"""`cell view` is registered, and bad input is one line with exit 2 before any server starts."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from cell.cli import app


def test_view_is_registered() -> None:
    assert "cell.cli.view" in app.COMMANDS


def test_building_the_cli_does_not_import_viser() -> None:
    # In a fresh interpreter: this one may have imported viser for another test.
    code = "import sys, cell.cli.app as a; a.build_parser(); print('viser' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, timeout=60)
    assert out.stdout.strip() == "False"


@pytest.mark.parametrize(
    ("argv", "words"),
    [
        (["DIR"], "results folder"),
        (["DIR", "--port", "70000"], "--port"),
        ([], "--scene"),
        (["DIR", "--scene", "bowl"], "one of the two"),
    ],
)
def test_view_rejects_bad_input(tmp_path: Path, capsys: pytest.CaptureFixture, argv: list[str], words: str) -> None:
    argv = [str(tmp_path) if a == "DIR" else a for a in argv]
    assert app.main(["view", *argv]) == 2
    err = capsys.readouterr().err
    assert words in err and len(err.strip().splitlines()) == 1
