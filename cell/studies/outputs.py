"""What a study writes: `results.csv`, `best.toml`, its plots and `report.html` (in the run report's style).

Plots: a heat map of the objective for two parameters, parallel coordinates for more (one line per
evaluation, coloured by the objective), the objective against one parameter for one, and the history
(each evaluation's objective and the best so far) for every search.
"""

from __future__ import annotations

import csv
import html
import json
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib import colormaps

from cell.figures import figure, save_png
from cell.studies.driver import best, score
from cell.studies.evaluate import METRICS
from cell.studies.spec import Study
from cell.viz.report import CSS, image

RESULTS = "results.csv"
BEST = "best.toml"
REPORT = "report.html"
SUMMARY = "study.json"


def _cell(v: Any) -> Any:
    return "" if v is None else json.dumps(v) if isinstance(v, list | dict) else v


def write_csv(study: Study, rows: Sequence[dict[str, Any]], path: Path) -> None:
    """One row per evaluation: index, hash, status, reason, each parameter, each metric, feasible, wall_s."""
    metrics = METRICS[study.experiment]
    keys = [p.key for p in study.parameters]
    with path.open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["index", "hash", "status", "reason", *keys, *metrics, "feasible", "wall_s"])
        for i, r in enumerate(rows):
            w.writerow(
                [
                    i,
                    r["hash"],
                    r["status"],
                    r["reason"],
                    *(_cell(r["params"].get(k)) for k in keys),
                    *(_cell(r["metrics"].get(m)) for m in metrics),
                    score(study, r) is not None,
                    "" if r["wall_s"] is None else f"{r['wall_s']:.3f}",
                ]
            )


def _objective(study: Study, rows: Sequence[dict[str, Any]]) -> np.ndarray:
    """The objective of each row, NaN where it failed or is infeasible."""
    return np.array([np.nan if (s := score(study, r)) is None else s for r in rows], float)


def _numeric(values: Sequence[Any]) -> tuple[np.ndarray, list[str] | None]:
    """Numbers for an axis; labels when the values are not all numbers (then their index)."""
    if all(isinstance(v, int | float) and not isinstance(v, bool) for v in values):
        return np.asarray(values, float), None
    labels = sorted({json.dumps(v) for v in values})
    return np.array([labels.index(json.dumps(v)) for v in values], float), labels


def plot_history(study: Study, rows: Sequence[dict[str, Any]], path: Path) -> None:
    """Each evaluation's objective (infeasible ones marked at the bottom) and the best so far."""
    y = _objective(study, rows)
    fig = figure(6.0, 3.6)
    ax = fig.add_subplot()
    x = np.arange(len(y))
    ok = np.isfinite(y)
    ax.plot(x[ok], y[ok], "o", color="#5b7ea4", label="feasible evaluation")
    if ok.any():
        acc = np.fmax.accumulate if study.maximize else np.fmin.accumulate
        ax.step(x, acc(np.where(ok, y, np.nan)), where="post", color="#d9822b", label="best so far")
        low = np.nanmin(y)
        ax.plot(x[~ok], np.full((~ok).sum(), low), "x", color="#c62828", label="failed or infeasible")
    ax.set_xlabel("evaluation (proposal order)")
    ax.set_ylabel(study.objective)
    ax.set_title(f"{study.name}: {study.search.value} search")
    ax.legend(loc="best", fontsize=8)
    save_png(fig, path)


def plot_heatmap(study: Study, rows: Sequence[dict[str, Any]], path: Path) -> None:
    """The objective over two parameters (the mean where a cell holds several evaluations)."""
    a, b = study.parameters[:2]
    xa, la = _numeric([r["params"][a.key] for r in rows])
    xb, lb = _numeric([r["params"][b.key] for r in rows])
    ua, ub = np.unique(xa), np.unique(xb)
    z = np.full((len(ub), len(ua)), np.nan)
    y = _objective(study, rows)
    for i, va in enumerate(ua):
        for j, vb in enumerate(ub):
            sel = (xa == va) & (xb == vb) & np.isfinite(y)
            if sel.any():
                z[j, i] = y[sel].mean()
    fig = figure(6.0, 4.6)
    ax = fig.add_subplot()
    im = ax.imshow(z, origin="lower", aspect="auto", cmap="viridis")
    ax.set_xticks(range(len(ua)), la if la else [f"{v:g}" for v in ua], rotation=45)
    ax.set_yticks(range(len(ub)), lb if lb else [f"{v:g}" for v in ub])
    for i in range(len(ua)):
        for j in range(len(ub)):
            ax.text(i, j, "×" if np.isnan(z[j, i]) else f"{z[j, i]:.3g}", ha="center", va="center", color="w")
    ax.set_xlabel(a.key)
    ax.set_ylabel(b.key)
    ax.set_title(f"{study.objective} (× failed or infeasible)")
    fig.colorbar(im, ax=ax, label=study.objective)
    save_png(fig, path)


def plot_parallel(study: Study, rows: Sequence[dict[str, Any]], path: Path) -> None:
    """Parallel coordinates: one axis per parameter and one for the objective, each scaled to [0, 1]."""
    cols = [_numeric([r["params"][p.key] for r in rows])[0] for p in study.parameters]
    y = _objective(study, rows)
    cols.append(np.where(np.isfinite(y), y, np.nan))
    names = [p.key for p in study.parameters] + [study.objective]
    data = np.array(cols, float)
    lo, hi = np.nanmin(data, axis=1, keepdims=True), np.nanmax(data, axis=1, keepdims=True)
    span = np.where(hi - lo > 0, hi - lo, 1.0)
    scaled = (data - lo) / span
    fig = figure(7.5, 4.2)
    ax = fig.add_subplot()
    cmap = colormaps["viridis"]
    finite = np.isfinite(y)
    norm = (y - np.nanmin(y)) / max(np.nanmax(y) - np.nanmin(y), 1e-300) if finite.any() else y
    for k in range(data.shape[1]):
        if finite[k]:
            ax.plot(range(len(names)), scaled[:, k], color=cmap(norm[k]), alpha=0.8)
        else:
            ax.plot(range(len(names) - 1), scaled[:-1, k], color="#c62828", alpha=0.3, ls="--")
    ax.set_xticks(range(len(names)), names, rotation=20, fontsize=8)
    for i in range(len(names)):
        ax.axvline(i, color="#888", lw=0.5)
        ax.text(i, -0.06, f"{lo[i, 0]:.4g}", ha="center", fontsize=7)
        ax.text(i, 1.03, f"{hi[i, 0]:.4g}", ha="center", fontsize=7)
    ax.set_ylim(-0.1, 1.1)
    ax.set_yticks([])
    ax.set_title(f"{study.name}: parallel coordinates (dashed: failed or infeasible)")
    save_png(fig, path)


def plot(study: Study, rows: Sequence[dict[str, Any]], folder: Path) -> list[Path]:
    """Every plot of a study, in `folder`."""
    out = [folder / "history.png"]
    plot_history(study, rows, out[0])
    if len(study.parameters) == 2:
        out.append(folder / "heatmap.png")
        plot_heatmap(study, rows, out[-1])
    elif len(study.parameters) > 2:
        out.append(folder / "parallel.png")
        plot_parallel(study, rows, out[-1])
    return out


def summary(study: Study, rows: Sequence[dict[str, Any]], computed: int, wall_s: float) -> dict[str, Any]:
    """`study.json`: the counts, the best point and its figures."""
    top = best(study, rows)
    return {
        "study": study.name,
        "file": str(study.file),
        "experiment": study.experiment.value,
        "scenario": str(study.scenario_file),
        "search": study.search.value,
        "objective": study.objective,
        "goal": "max" if study.maximize else "min",
        "evaluations": len(rows),
        "computed": computed,
        "failed": sum(r["status"] != "ok" for r in rows),
        "feasible": sum(score(study, r) is not None for r in rows),
        "best": None
        if top is None
        else {"hash": top["hash"], "params": top["params"], "metrics": top["metrics"], "objective": score(study, top)},
        "wall_time_s": wall_s,
    }


def page(study: Study, rows: Sequence[dict[str, Any]], info: dict[str, Any], images: Sequence[Path]) -> str:
    """The HTML of the study's `report.html`: the best point, the plots, every evaluation, the study file."""
    top = info["best"]
    verdict = (
        '<span class="bad">no feasible point</span>'
        if top is None
        else f'<span class="ok">best {html.escape(study.objective)} = {top["objective"]:.6g}</span>'
    )
    keys = [p.key for p in study.parameters]
    metrics = METRICS[study.experiment]
    head = "".join(f"<th>{html.escape(k)}</th>" for k in ["#", "status", *keys, *metrics, "reason"])
    body = []
    for i, r in enumerate(rows):
        cls = "ok" if score(study, r) is not None else "bad"
        cells = [str(i), r["status"], *(json.dumps(r["params"].get(k)) for k in keys)]
        cells += [_short(r["metrics"].get(m)) for m in metrics]
        cells.append(r["reason"])
        body.append(f'<tr class="{cls}">' + "".join(f"<td class=num>{html.escape(c)}</td>" for c in cells) + "</tr>")
    facts = [
        ("experiment", study.experiment.value),
        ("base scenario", str(study.scenario_file)),
        ("search", f"{study.search.value} (seed {study.seed})"),
        ("objective", f"{'maximise' if study.maximize else 'minimise'} {study.objective}"),
        ("constraints", ", ".join(_constraint(c) for c in study.constraints) or "-"),
        ("evaluations", f"{info['evaluations']} ({info['computed']} computed now, {info['failed']} failed)"),
        ("feasible", str(info["feasible"])),
        ("best parameters", "-" if top is None else json.dumps(top["params"])),
        ("wall time", f"{info['wall_time_s']:.1f} s"),
    ]
    table = "".join(f"<tr><th>{html.escape(k)}</th><td class=num>{html.escape(v)}</td></tr>" for k, v in facts)
    figures = "".join(f"<figure>{image(p)}<figcaption>{html.escape(p.stem)}</figcaption></figure>" for p in images)
    return "".join(
        [
            "<!doctype html>",
            '<html lang="en"><head><meta charset="utf-8">',
            '<meta name="viewport" content="width=device-width, initial-scale=1">',
            f"<title>cell study: {html.escape(study.name)}</title>",
            f"<style>{CSS}</style></head><body>",
            f"<h1>{html.escape(study.name)}: {verdict}</h1>",
            f'<p class="sub">study file {html.escape(str(study.file))} &middot; best scenario in {BEST} '
            f"(<code>cell run {BEST}</code>)</p>",
            "<h2>Summary</h2>",
            f"<table>{table}</table>",
            "<h2>Plots</h2>",
            figures,
            "<h2>Evaluations</h2>",
            f"<table><tr>{head}</tr>{''.join(body)}</table>",
            "<h2>Study file</h2>",
            f"<pre>{html.escape(study.file.read_text(encoding='utf-8-sig'))}</pre>",
            "</body></html>",
        ]
    )


def _short(v: Any) -> str:
    if v is None:
        return "-"
    if isinstance(v, bool):
        return "yes" if v else "no"
    return f"{v:.4g}" if isinstance(v, float) else str(v)


def _constraint(c: Any) -> str:
    if c.min is None and c.max is None:
        return c.metric
    return " and ".join(
        t
        for t in (
            f"{c.metric} >= {c.min:g}" if c.min is not None else "",
            f"{c.metric} <= {c.max:g}" if c.max is not None else "",
        )
        if t
    )


def write(study: Study, rows: Sequence[dict[str, Any]], folder: Path, computed: int, wall_s: float) -> dict[str, Any]:
    """Write `results.csv`, `best.toml` (when a point is feasible), `study.json`, the plots and `report.html`.

    Returns:
        The `study.json` content.
    """
    write_csv(study, rows, folder / RESULTS)
    info = summary(study, rows, computed, wall_s)
    top = best(study, rows)
    if top is not None:
        (folder / BEST).write_text(top["text"], encoding="utf-8")
    (folder / SUMMARY).write_text(json.dumps(info, indent=2) + "\n")
    images = plot(study, rows, folder)
    (folder / REPORT).write_text(page(study, rows, info, images), encoding="utf-8")
    return info
