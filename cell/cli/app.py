"""The `cell` command line. Each sub-command lives in `cell/cli/<name>.py` with a `register()`."""

from __future__ import annotations

import argparse
import importlib
import os
import sys
import tempfile
import traceback
from collections.abc import Sequence

from cell.errors import CellError, PhysicsError
from cell.output import committed

#: Sub-command modules, in the order `cell --help` lists them.
COMMANDS = (
    "cell.cli.bowl_radius",
    "cell.cli.study",
    "cell.cli.run",
    "cell.cli.scenarios",
    "cell.cli.scene",
    "cell.cli.render",
    "cell.cli.view",
    "cell.cli.plan",
    "cell.cli.export",
    "cell.cli.replay",
    "cell.cli.arm",
    "cell.cli.platform",
    "cell.cli.workspace",
    "cell.cobot3dp.cli",
    "cell.cli.bench",
)


def build_parser() -> argparse.ArgumentParser:
    """Build the top-level parser with every registered sub-command."""
    parser = argparse.ArgumentParser(prog="cell", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for name in COMMANDS:
        importlib.import_module(name).register(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run the CLI. Returns the exit code: 0 ok, 1 ran but the result is not valid (or the simulation hit a
    physics fault), 2 bad input, 3 internal error, 130 interrupted, 141 the output's reader left."""
    try:
        parser = build_parser()  # imports every command's modules: a Ctrl-C here is one line too
    except KeyboardInterrupt:
        print("cell: interrupted while starting; nothing was written", file=sys.stderr)
        return 130
    args = parser.parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except KeyboardInterrupt:
        out = getattr(args, "out", None)
        if out is not None and committed(out):
            # Too late to stop: the new results are whole in place, only the last prints were cut short.
            print(f"cell: interrupted after the new results were written to {out} (whole)", file=sys.stderr)
        else:
            print("cell: interrupted; nothing was written (previous results are kept)", file=sys.stderr)
        return 130
    except PhysicsError as exc:
        # The input was fine but the simulation failed: no results are written, the cause is printed.
        print(f"cell: physics fault: {exc}", file=sys.stderr)
        return 1
    except CellError as exc:
        print(f"cell: error: {exc}", file=sys.stderr)
        return 2
    except BrokenPipeError:
        # The reader left (`cell ... | head`): stop quietly, as a SIGPIPE'd tool does, and keep the interpreter's
        # final flush of stdout from failing again (Python docs, "Note on SIGPIPE").
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 141
    except Exception as exc:  # the last line of defence: one line, the traceback in a crash file
        crash = _crash_file(exc)
        print(f"cell: internal error: {type(exc).__name__}: {_short(str(exc))} (details in {crash})", file=sys.stderr)
        return 3


def _short(text: str, limit: int = 200) -> str:
    """One line of at most `limit` characters."""
    text = " ".join(text.split())
    return text if len(text) <= limit else text[: limit - 3] + "..."


def _crash_file(exc: BaseException) -> str:
    """Write the traceback of an unexpected exception to a file in the temporary folder; return its path."""
    fd, path = tempfile.mkstemp(prefix="cell-crash-", suffix=".txt")
    with os.fdopen(fd, "w") as fh:
        fh.write(f"cell {' '.join(sys.argv[1:])}\n\n")
        fh.write("".join(traceback.format_exception(exc)))
    return path


if __name__ == "__main__":
    sys.exit(main())
