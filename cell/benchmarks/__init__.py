"""Benchmarks for `cell bench`. Each module defines `rows(repeats: int) -> list[Row]`."""
