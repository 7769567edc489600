"""Frames of one long-horizon run, rendered by MuJoCo (EGL, offscreen): the picture of what the
program does, phase by phase, for the README (a Rerun screenshot needs a display).

    .venv/bin/python benchmarks/long_horizon_frames.py [--seed 60000] [--out PNG]

(default ``--out``: ``benchmarks/results/long_horizon/frames.png``)

Runs the program once on the layout of ``--seed`` with the default settings and renders the
scene at the start and when each phase ends (its ``success`` event), plus mid-phase frames of
``push`` and ``dock``; writes a 2 x 4 grid with each frame's time and phase (matplotlib, Agg).
Camera: free, looking at (0.45, 0.25, 0.1) m in the arm base frame from 1.5 m, azimuth 200°,
elevation -35°.
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")  # offscreen rendering; must precede the mujoco import

import matplotlib  # noqa: E402

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import mujoco  # noqa: E402
import numpy as np  # noqa: E402

from envs.long_horizon_scene import LongHorizonLayout  # noqa: E402
from envs.long_horizon_sim import LongHorizonSim  # noqa: E402
from handroid_data.episode_sink import EpisodeSink  # noqa: E402
from policies.long_horizon.phases import long_horizon_phases  # noqa: E402
from policies.long_horizon.program import run_program  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
MID_PHASE = {"push": 15.0, "dock": 8.0}
"""Extra frames: seconds after these phases start."""


class FrameSink(EpisodeSink):
    """An episode sink that records nothing (the protocol's methods do nothing) but renders a
    frame at the events that matter."""

    def __init__(self, sim: LongHorizonSim, renderer: mujoco.Renderer, camera: mujoco.MjvCamera) -> None:
        self.sim, self.renderer, self.camera = sim, renderer, camera
        self.frames: list[tuple[float, str, np.ndarray]] = []
        self.phase_start: dict[str, float] = {}

    def grab(self, label: str) -> None:
        self.renderer.update_scene(self.sim.data, self.camera)
        self.frames.append((self.sim.data.time, label, self.renderer.render().copy()))

    def log_event(self, t: float, kind: str, **fields) -> None:
        phase = fields.get("phase")
        if kind == "start":
            self.grab("start: docked as a hand")
        elif kind == "task" and "index" in fields:
            self.phase_start[phase] = t
        elif kind == "success":
            self.grab(f"{phase} {'done' if fields.get('success') else 'FAILED'}")

    def log_joint_states(self, t: float, *args) -> None:
        for phase, after in MID_PHASE.items():
            start = self.phase_start.get(phase)
            key = f"{phase} +{after:g} s"
            if start is not None and t >= start + after and all(label != key for _, label, _ in self.frames):
                self.grab(key)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seed", type=int, default=60000)
    parser.add_argument("--out", type=Path, default=ROOT / "benchmarks/results/long_horizon/frames.png")
    args = parser.parse_args()
    sim = LongHorizonSim(LongHorizonLayout.from_seed(args.seed), cloud_seed=args.seed)
    camera = mujoco.MjvCamera()
    camera.lookat[:] = (0.45, 0.25, 0.1)
    camera.distance, camera.azimuth, camera.elevation = 1.5, 200.0, -35.0
    sink = FrameSink(sim, mujoco.Renderer(sim.model, 360, 480), camera)
    result = run_program(sim, long_horizon_phases(), sink)
    frames = sorted(sink.frames, key=lambda f: f[0])[:8]
    fig, axes = plt.subplots(2, 4, figsize=(16, 6.6))
    for ax in axes.ravel():
        ax.axis("off")
    for ax, (t, label, image) in zip(axes.ravel(), frames, strict=False):
        ax.imshow(image)
        ax.set_title(f"{t:5.1f} s  {label}", fontsize=10)
    title = f"long-horizon task, layout seed {args.seed}: {result.reason} ({result.end_s:.0f} s simulated)"
    fig.suptitle(title)
    fig.tight_layout()
    args.out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(args.out, dpi=80)
    print(f"{result.reason}; {len(frames)} frames -> {args.out}")


if __name__ == "__main__":
    main()
