"""Memory figures: the peak resident memory of planning and of a full run of each bundled scenario.

Each figure comes from a fresh interpreter (`python -m cell.bench.memory plan|run SCENARIO`), so one
scenario's peak does not hide in another's: its peak resident memory, imports included, is the high-water
mark of its own address space (Linux ``VmHWM``), not ``ru_maxrss``, which a spawned process inherits from
its parent (Linux keeps the larger of the two across fork/vfork and exec: a child of a 600 MB pytest
reported 600 MB).
The rows also give the work budget's estimate (`cell.study.budget`) next to each measurement.
"""

from __future__ import annotations

import json
import resource
import subprocess
import sys

from cell.bench.core import Row
from cell.layup.paths import quality
from cell.layup.tows import plan
from cell.resources import scenarios_path
from cell.study import budget, pipeline, scenario

#: The bundled scenarios measured.
NAMES = ("bowl_paper", "plane", "mesh", "y_shape")


def peak_mb() -> float:
    """This process's peak resident memory so far [MB]: ``VmHWM`` of /proc/self/status (kB), the peak of
    this program's own memory; where there is no /proc, ``ru_maxrss`` (which may include the parent's)."""
    try:
        with open("/proc/self/status") as fh:
            for line in fh:
                if line.startswith("VmHWM:"):
                    return float(line.split()[1]) / 1024.0
    except OSError:
        pass
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def measure(what: str, name: str) -> dict:
    """Peak memory [MB] of planning (tows and quality, as `cell plan`) or running one bundled scenario, in a
    fresh process."""
    proc = subprocess.run(
        [sys.executable, "-m", "cell.bench.memory", what, str(scenarios_path() / f"{name}.toml")],
        capture_output=True,
        text=True,
        check=True,
    )
    return json.loads(proc.stdout.strip().splitlines()[-1])


def rows(repeats: int) -> list[Row]:
    """plan_peak_mb and run_peak_mb: the largest peak over the bundled scenarios, each scenario in extra."""
    del repeats  # a peak is a peak: one run each
    out = []
    for what in ("plan", "run"):
        figures = {name: measure(what, name) for name in NAMES}
        worst = max(figures.values(), key=lambda f: f["peak_mb"])
        out.append(
            Row(
                f"{what}_peak_mb",
                worst["peak_mb"],
                "MB",
                higher_is_better=False,
                extra={"scenarios": figures},
            )
        )
    return out


def _child(what: str, path: str) -> dict:
    sc = scenario.load(path, simulate=what == "run")
    est = budget.estimate(
        sc.mandrel, sc.layup, speed=sc.program.speed, timestep=sc.timestep, control_dt=sc.program.control_dt
    )
    if what == "plan":
        quality(plan(sc.mandrel, sc.layup), sc.mandrel)  # what `cell plan` does
    else:
        pipeline.execute(sc)
    return {"peak_mb": peak_mb(), "estimate_mb": est.memory_mb}


if __name__ == "__main__":
    print(json.dumps(_child(sys.argv[1], sys.argv[2])))
