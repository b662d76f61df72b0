"""Fuzzing the scenario reader and `cell plan` with mutated bundled scenarios (hypothesis, seeded, bounded).

A mutation replaces, deletes or adds one key anywhere in a bundled scenario: wrong types, NaN and
infinities, huge and tiny numbers, deep nesting, unicode, missing and extra keys. The reader must either
load the result or raise `ConfigError`; `cell plan` must finish inside its time budget with exit 0, or
refuse with exit 2 and one line, never the internal-error exit 3. A case that fails goes into
`tests/fuzz_corpus/` (one small TOML named for what it breaks), which the fast tier re-runs.
"""

from __future__ import annotations

import time
import tomllib
from pathlib import Path

import pytest
import tomli_w
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from cell.cli.app import main
from cell.errors import ConfigError
from cell.study import scenario

#: The bundled scenarios of this checkout.
SCENARIOS = Path(__file__).resolve().parents[2] / "scenarios"

pytestmark = pytest.mark.slow

BUNDLED = ("bowl_paper", "plane", "mesh", "y_shape")
#: Longest a fuzzed `cell plan` may take [s]: the budget refuses work that would take longer.
PLAN_SECONDS = 60.0


def _base(name: str) -> dict:
    data = tomllib.loads((SCENARIOS / f"{name}.toml").read_text())
    if data["mandrel"].get("kind") == "mesh":  # the mutated copy lives elsewhere: point at the bundled mesh
        data["mandrel"]["path"] = str((SCENARIOS / data["mandrel"]["path"]).resolve())
    return data


NUMBERS = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from([0, -1, 1e-300, 1e-9, 1e-6, 0.05, 0.5, 1e6, 1e300, 2**63 - 1, -(2**63)]),
    st.integers(min_value=-(2**63), max_value=2**63 - 1),
)
SCALARS = st.one_of(NUMBERS, st.booleans(), st.text(max_size=40), st.just("\u202e\U0001f600\x00"))
VALUES = st.recursive(
    SCALARS,
    lambda inner: st.one_of(st.lists(inner, max_size=4), st.dictionaries(st.text(max_size=8), inner, max_size=3)),
    max_leaves=12,
)


def _nest(n: int) -> list:
    out: list = [1.0]
    for _ in range(n):
        out = [out]
    return out


DEEP = st.integers(min_value=1, max_value=400).map(_nest)


@st.composite
def mutated(draw: st.DrawFn) -> dict:
    data = _base(draw(st.sampled_from(BUNDLED)))
    tables = [k for k, v in data.items() if isinstance(v, dict)]
    where = draw(st.sampled_from(["top", *tables, *(["new_table"] if draw(st.booleans()) else [])]))
    target = data if where == "top" else data.setdefault(where, {})
    keys = sorted(target)
    action = draw(st.sampled_from(["replace", "delete", "add"] if keys else ["add"]))
    if action == "delete":
        del target[draw(st.sampled_from(keys))]
    else:
        key = draw(st.sampled_from(keys)) if action == "replace" else draw(st.text(min_size=1, max_size=12))
        target[key] = draw(st.one_of(VALUES, DEEP))
    return data


def _write(tmp_path: Path, data: dict) -> Path | None:
    try:
        text = tomli_w.dumps(data)
    except (TypeError, ValueError):  # not representable in TOML (e.g. a NUL in a key): nothing to test
        return None
    f = tmp_path / "fuzz.toml"
    f.write_text(text, encoding="utf-8")
    return f


@settings(max_examples=300, derandomize=True, database=None, deadline=None, suppress_health_check=list(HealthCheck))
@given(data=mutated())
def test_the_reader_loads_or_raises_config_error(tmp_path_factory, data):
    f = _write(tmp_path_factory.mktemp("read"), data)
    if f is None:
        return
    try:
        scenario.load(f, simulate=False)
    except ConfigError as exc:
        assert "\n" not in str(exc) and len(str(exc)) < 1000


@settings(max_examples=40, derandomize=True, database=None, deadline=None, suppress_health_check=list(HealthCheck))
@given(data=mutated())
def test_plan_finishes_within_its_budget_or_refuses(tmp_path_factory, capsys, data):
    root = tmp_path_factory.mktemp("plan")
    f = _write(root, data)
    if f is None:
        return
    out = root / "out"
    start = time.perf_counter()
    code = main(["plan", str(f), "--out", str(out)])
    took = time.perf_counter() - start
    err = capsys.readouterr().err.strip()
    assert code in (0, 2), err
    assert took < PLAN_SECONDS
    if code == 2:
        assert err.startswith("cell: error: ") and "\n" not in err
        assert not out.exists()
    else:
        assert (out / "quality.json").is_file()
