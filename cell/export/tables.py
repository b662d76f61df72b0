"""Number tables in text files, written at fixed decimals and read back with the line of every row.

A reader refuses a table whose header differs, a row with the wrong number of fields, and a field that is
not a finite number, naming the file, the line and the value (`ConfigError`, exit 2).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from cell.errors import ConfigError


def fmt(values: np.ndarray, decimals: int) -> list[str]:
    """Each value at `decimals` decimals, without a negative zero."""
    return [f"{v:.{decimals}f}".replace("-0." + "0" * decimals, "0." + "0" * decimals) for v in values]


def number(text: str, file: str, line: int, column: str) -> float:
    """A finite number read from a program file."""
    try:
        value = float(text)
    except ValueError:
        value = float("nan")
    if not np.isfinite(value):
        raise ConfigError(file, f"line {line} {column}", text.strip(), "a finite number")
    return value


def write_csv(path: Path, columns: list[str], data: np.ndarray, decimals: list[int]) -> None:
    """A CSV table: the header, then one row of `data` (K, C) per line, column c at `decimals[c]`."""
    cols = [fmt(data[:, c], d) for c, d in enumerate(decimals)]
    lines = (
        [",".join(columns), *(",".join(row) for row in zip(*cols, strict=True))] if len(data) else [",".join(columns)]
    )
    path.write_text("\n".join(lines) + "\n")


def read_csv(path: Path, columns: list[str]) -> tuple[np.ndarray, np.ndarray]:
    """A table written by `write_csv`: the values (K, C) and the line of each row (K,), 1-based."""
    name = path.name
    try:
        text = path.read_text()
    except OSError as exc:
        raise ConfigError(str(path), "file", "unreadable", f"a readable program file ({exc.strerror})") from None
    lines = text.splitlines()
    if not lines or lines[0].strip().split(",") != columns:
        raise ConfigError(name, "line 1 header", lines[0] if lines else "", ",".join(columns))
    rows, where = [], []
    for i, line in enumerate(lines[1:], start=2):
        if not line.strip():
            continue
        fields = line.split(",")
        if len(fields) != len(columns):
            raise ConfigError(name, f"line {i}", line, f"{len(columns)} comma-separated numbers ({','.join(columns)})")
        rows.append([number(f, name, i, c) for f, c in zip(fields, columns, strict=True)])
        where.append(i)
    return np.array(rows, float).reshape(-1, len(columns)), np.array(where, int)


def check_times(t: np.ndarray, lines: np.ndarray, period: float, name: str, decimals: int = 6) -> None:
    """Row k of a program table must be stamped k x period (to the written resolution, 10^-decimals s)."""
    bad = np.flatnonzero(np.abs(t - np.arange(len(t)) * period) > 1.5 * 10.0**-decimals)
    if len(bad):
        k = int(bad[0])
        raise ConfigError(name, f"line {lines[k]} t_s", t[k], f"{k * period:.6f} (row {k} x the period {period:g} s)")
