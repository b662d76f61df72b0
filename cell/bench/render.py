"""Off-screen rendering speed: frames of the bowl run's replay at 640 x 480 with the placed-tow overlay."""

from __future__ import annotations

import os
import statistics
import tempfile
import time
from pathlib import Path

import mujoco
import numpy as np

from cell.bench import Row
from cell.resources import scenarios_path
from cell.study import pipeline, scenario
from cell.viz import report
from cell.viz.render import Recording, Renderer, frame_rows, write_video

WIDTH, HEIGHT = 640, 480
#: Frames timed per repeat, spread evenly over the run (so the overlay grows from none to all tows).
FRAMES = 40


def rows(repeats: int) -> list[Row]:
    sc = scenario.load(scenarios_path() / "bowl_paper.toml")
    outcome = pipeline.execute(sc)
    assert outcome.log is not None, "the bundled bowl is reachable, so it was simulated"
    rec = Recording.of(outcome.log)
    overlay = report.tow_timeline(rec, sc, outcome.path)
    model = pipeline.plan(sc)[2].model
    data = mujoco.MjData(model)
    picks = np.linspace(0, len(rec.t) - 1, FRAMES).round().astype(int)

    def frame(r: Renderer, k: int) -> np.ndarray:
        data.qpos[:] = rec.qpos[k]
        mujoco.mj_forward(model, data)
        return r.render(data, "overview", tows=overlay.at(rec.t[k]), mandrel_pose=rec.mandrel_pose(k))

    fps, last = [], []
    with Renderer(model, WIDTH, HEIGHT) as r:
        frame(r, int(picks[-1]))  # warm-up: GL context, shaders, buffers
        for _ in range(max(1, repeats)):
            t0 = time.perf_counter()
            for k in picks:
                frame(r, int(k))
            fps.append(FRAMES / (time.perf_counter() - t0))
            t0 = time.perf_counter()
            for _ in range(5):
                frame(r, int(picks[-1]))
            last.append(5 / (time.perf_counter() - t0))
    # The whole video as `cell run --video` writes it, H.264 encoding included (one run: it is long).
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        n = write_video(Path(tmp) / "video.mp4", model, rec, overlay, WIDTH, HEIGHT, fps=sc.output.fps)
        video_fps = n / (time.perf_counter() - t0)
    return [
        Row(
            "render_fps",
            statistics.median(fps),
            "frames/s",
            goal=15.0,
            extra={
                "size": f"{WIDTH}x{HEIGHT}",
                "preset": "overview",
                "scenario": "bowl_paper.toml",
                "frames": FRAMES,
                "all_tows_fps": statistics.median(last),
                "tow_boxes": len(overlay.tows),
                "video_fps_with_encoding": video_fps,
                "video_frames": n,
                "mujoco_gl": os.environ.get("MUJOCO_GL"),
                "samples": fps,
                "frames_per_video": len(frame_rows(rec.t, sc.output.fps)),
            },
        ),
    ]
