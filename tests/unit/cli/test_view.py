"""`cell view` is registered, and bad input is one line with exit 2 before any server starts."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

import cell
from cell.cli import app


def test_view_is_registered() -> None:
    assert "cell.cli.view" in app.COMMANDS


def _run_at_import(node: ast.AST) -> list[ast.AST]:
    """The statements under ``node`` that run when its module is imported: not in a function body, not
    under ``if TYPE_CHECKING``."""
    out: list[ast.AST] = []
    for child in ast.iter_child_nodes(node):
        if isinstance(child, ast.FunctionDef | ast.AsyncFunctionDef | ast.Lambda):
            continue
        if isinstance(child, ast.If) and ast.unparse(child.test) == "TYPE_CHECKING":
            continue
        out += [child, *_run_at_import(child)]
    return out


def test_viser_is_imported_only_inside_functions() -> None:
    # viser is heavy and only `cell view` serves it: importing any module of `cell` (every command builds
    # its parser from all of them) does not import it.
    for file in Path(cell.__file__).parent.rglob("*.py"):
        text = file.read_text(encoding="utf-8")
        if "viser" not in text:
            continue
        for node in _run_at_import(ast.parse(text)):
            names = [a.name for a in node.names] if isinstance(node, ast.Import) else []
            names += [node.module or ""] if isinstance(node, ast.ImportFrom) else []
            assert not any(n.split(".")[0] == "viser" for n in names), file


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
