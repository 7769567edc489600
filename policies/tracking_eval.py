"""``handroid eval track``: a tracking policy and open-loop playback of the same reference, on
randomised held-out episodes through ``SimRobot``, in one table.

Episode ``i`` of a run with ``--seed S`` draws its physics from the generator
``SeedSequence([EVAL_STREAM, S, i])``; training draws from ``default_rng(S)``, a different
stream, so evaluation physics are disjoint from every training episode's. Open-loop playback
gets the same physics as the policy's episode of the same index. Writes into ``out``:
``results.json`` (``{"episodes", "falls", "joint_error_rad", "body_pos_error_m",
"distance_ratio", "tracked_s", ..., "open_loop": {same figures}, "per_episode": [...]}``;
``tracked_s`` is the mean simulated time the figures cover, until the end or a fall), ``results.md``,
``joints.png`` (tracked vs reference controlled joints of episode 0) and ``hip_path.png``
(the hip's path of every episode, both modes); with ``record``, one MCAP episode per rollout
(``policy_<i>.mcap`` / ``open_loop_<i>.mcap``, source ``policy``).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from envs.randomization import Randomization
from envs.tracking_task import CONTROLLED
from handroid_data.atomic_file import atomic_output
from handroid_data.errors import HandroidError, check_output
from handroid_data.reference_motion import ReferenceMotion
from handroid_data.spec import SPEC
from policies.tracking.evaluate import EpisodeResult, open_recording, run_episode
from policies.tracking.plot import plot_hip_path, plot_joints
from policies.tracking.policy import TrackingController, TrackingPolicy

EVAL_STREAM = 7_919_001
"""First word of every evaluation seed sequence (training uses ``default_rng(seed)``)."""
FIGURES = ("joint_error_rad", "body_pos_error_m", "distance_ratio", "tracked_s")


def summary(results: list[EpisodeResult]) -> dict:
    """``episodes``, ``falls`` and the mean of each figure over the episodes."""
    out: dict = {"episodes": len(results), "falls": int(sum(r.fell for r in results))}
    for key in FIGURES:
        values = [getattr(r, key) for r in results if getattr(r, key) is not None]
        out[key] = float(np.mean(values)) if values else None
    return out


def evaluate_tracking(
    policy_dir: Path,
    episodes: int,
    seed: int,
    out: Path,
    reference_path: Path | None = None,
    record: bool = False,
    randomization: Randomization | None = None,
    pushes: bool = False,
) -> dict:
    """Run ``episodes`` of the policy and of open-loop playback; write the files (module
    docstring) and return the ``results.json`` payload. ``randomization`` defaults to the
    policy's training ranges."""
    if episodes < 1:
        raise HandroidError(f"episodes: expected an integer >= 1, got {episodes}")
    out = check_output(out, "out", folder=True)
    policy = TrackingPolicy.load(policy_dir)
    reference = ReferenceMotion.load(reference_path) if reference_path is not None else policy.motion
    r = randomization if randomization is not None else policy.task.randomization
    out.mkdir(parents=True, exist_ok=True)
    runs: dict[str, list[EpisodeResult]] = {"policy": [], "open_loop": []}
    for i in range(episodes):
        for mode in runs:
            rng = np.random.default_rng(np.random.SeedSequence([EVAL_STREAM, seed, i]))
            controller = TrackingController(policy, reference) if mode == "policy" else None
            task = f"track {Path(reference_path or policy_dir).name}"
            writer = open_recording(out / f"{mode}_{i:03d}.mcap", task, seed=seed) if record else None
            try:
                runs[mode].append(run_episode(reference, controller, None, rng, r, writer, pushes))
            finally:
                if writer is not None:
                    writer.close()
    payload = {
        **summary(runs["policy"]),
        "open_loop": summary(runs["open_loop"]),
        "policy": str(policy_dir),
        "reference": str(reference_path) if reference_path else str(Path(policy_dir) / "reference.npz"),
        "seed": seed,
        "eval_seeds": f"SeedSequence([{EVAL_STREAM}, {seed}, i]) for i < {episodes}",
        "randomization": {k: v for k, v in vars(r).items()},
        "pushes": pushes,
        "per_episode": {mode: [res.figures() for res in rs] for mode, rs in runs.items()},
    }
    with atomic_output(out / "results.json", "w") as f:
        json.dump(payload, f, indent=1)
    with atomic_output(out / "results.md", "w") as f:
        f.write(results_table(payload))
    first = runs["policy"][0]
    names = [SPEC.joints[j].roles["humanoid"] for j in CONTROLLED]
    k = len(first.times)
    plot_joints(
        first.times,
        first.joint_pos[:, CONTROLLED],
        reference.joint_pos[:k, CONTROLLED],
        names,
        out / "joints.png",
        "tracked (policy) vs reference, episode 0",
    )
    a = reference.body_index(reference.anchor_body)
    paths = {f"{mode} {i}": res.anchor_path for mode, rs in runs.items() for i, res in enumerate(rs[:5])}
    plot_hip_path(paths, reference.body_pos[:, a], out / "hip_path.png", "hip link, top view")
    return payload


def results_table(payload: dict) -> str:
    """The Markdown table of a ``results.json`` payload, with the paper's figures."""
    rows = [
        "| | episodes | falls | tracked (s) | joint error (rad) | body position error (m) | distance ratio |",
        "| --- | --- | --- | --- | --- | --- | --- |",
    ]
    for label, d in (
        ("RL tracking policy (sim)", payload),
        ("open-loop playback (sim)", payload["open_loop"]),
    ):
        ratio = "–" if d["distance_ratio"] is None else f"{d['distance_ratio']:.2f}"
        rows.append(
            f"| {label} | {d['episodes']} | {d['falls']} | {d['tracked_s']:.2f} | "
            f"{d['joint_error_rad']:.4f} | {d['body_pos_error_m']:.4f} | {ratio} |"
        )
    rows.append("| paper, RL tracking (sim) | | | | 0.12 | 0.0019 | |")
    return "\n".join(rows) + "\n"
