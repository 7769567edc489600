"""Benchmark Rerun logging of a 60 s episode: batched ``send_columns`` against per-frame ``rr.log``.

The episode (built in memory, hand on the arm): Handroid's 27 joints and the arm's 7, measured
and commanded, the end-effector pose and target and the object pose at 100 Hz, a 512-point
object cloud and the operator's hand at 30 Hz, a handful of events. Both loggers write the same
entities to an ``.rrd`` file and include the same forward kinematics (MuJoCo, all frames):

1. ``send_columns``: :func:`handroid_data.viz.log_episode` (the ``handroid viz`` path), timed
   ``--repeats`` times after one warm-up, median reported;
2. per-frame ``rr.log``: for every robot frame, ``set_time`` then one ``rr.log`` per entity
   (body transforms, 68 joint scalars, poses; the cloud and hand when a new sample arrives).

``--mcap`` also writes the episode as MCAP and times reading it (``EpisodeReader`` decoding),
which ``handroid viz`` does before logging. Writes ``benchmarks/results/viz.json`` and prints
a summary (medians, ratio, real-time factor).
"""

from __future__ import annotations

import argparse
import json
import platform
import statistics
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np
import rerun as rr

from handroid_data.arm_spec import ARM_HOME
from handroid_data.spec import SPEC
from handroid_data.viz import layout as lay
from handroid_data.viz.episode import EventNote, OperatorSeries, PoseSeries, Series, VizEpisode
from handroid_data.viz.episode_log import log_episode, resample, skeleton_strips, xyzw
from handroid_data.viz.geometry import body_meshes
from handroid_data.viz.kinematics import RobotKinematics, scene_for

RESULTS = Path(__file__).resolve().parent / "results" / "viz.json"
RATE_HZ, CLOUD_HZ, HAND_HZ = 100, 30, 30


def make_episode(seconds: float, seed: int = 0) -> VizEpisode:
    """A hand-on-arm episode of ``seconds`` with every stream (SI units, base frame)."""
    rng = np.random.default_rng(seed)
    t = np.arange(int(seconds * RATE_HZ) + 1) / RATE_HZ
    q = np.asarray(SPEC.default_pose("hand")) + 0.3 * np.sin(t[:, None] + rng.uniform(0, 6, 27))
    arm = np.asarray(ARM_HOME) + 0.2 * np.sin(0.5 * t[:, None] + rng.uniform(0, 6, 7))
    unit = np.tile([1.0, 0.0, 0.0, 0.0], (len(t), 1))
    pos = np.stack([0.3 + 0.05 * np.sin(t), 0.05 * np.cos(t), np.full_like(t, 0.5)], axis=1)
    tc = np.arange(int(seconds * CLOUD_HZ) + 1) / CLOUD_HZ
    th = np.arange(int(seconds * HAND_HZ) + 1) / HAND_HZ
    wrist = np.tile(np.eye(4), (len(th), 1, 1))
    wrist[:, :3, 3] = np.stack([0.1 * np.sin(th), 0.1 * np.cos(th), np.ones_like(th)], axis=1)
    return VizEpisode(
        name="benchmark",
        embodiment="hand",
        joints=Series(t, q),
        commands=Series(t, q + 0.01),
        arm=Series(t, arm),
        arm_commands=Series(t, arm - 0.01),
        ee_pose=PoseSeries(t, pos, unit),
        ee_target=PoseSeries(t, pos + 0.005, unit),
        object_pose=PoseSeries(t, pos + [0.2, 0.0, -0.45], unit),
        points=Series(tc, rng.normal(0.0, 0.03, (len(tc), 512, 3)).astype(np.float32)),
        operator=OperatorSeries(th, rng.normal(0.0, 0.05, (len(th), 21, 3)), wrist, np.ones(len(th), bool)),
        notes=[EventNote(0.0, "start"), EventNote(0.0, "task text=benchmark"), EventNote(seconds, "end")],
        success=True,
    )


def _stream(path: Path) -> rr.RecordingStream:
    rec = rr.RecordingStream("handroid_viz_benchmark", recording_id=path.stem)
    rec.set_sinks(rr.FileSink(str(path)))
    return rec


def log_columns(ep: VizEpisode, path: Path) -> float:
    """Seconds to log ``ep`` with ``send_columns`` (the viz path) until flushed to ``path``."""
    rec = _stream(path)
    start = time.perf_counter()
    log_episode(ep, rec)
    rec.flush()
    seconds = time.perf_counter() - start
    rec.disconnect()
    return seconds


def log_per_frame(ep: VizEpisode, path: Path) -> float:
    """Seconds to log the same entities with one ``rr.log`` per entity and frame."""
    rec = _stream(path)
    start = time.perf_counter()
    kin = RobotKinematics(scene_for(ep.embodiment, ep.arm is not None))
    t = ep.joints.t
    assert ep.arm is not None and ep.commands is not None and ep.arm_commands is not None
    poses = kin.body_poses(ep.joints.values, resample(ep.arm.t, ep.arm.values, t))
    meshes = body_meshes(kin.model)
    for m in meshes:
        path_b = lay.GROUND if m.body_id == 0 else f"{lay.ROBOT}/{lay.safe_name(m.body_name)}"
        rec.log(path_b, rr.Mesh3D(vertex_positions=m.vertices, triangle_indices=m.triangles,
                                  vertex_normals=m.normals, vertex_colors=m.colors), static=True)  # fmt: skip
    moving = [
        (m.body_id, f"{lay.ROBOT}/{lay.safe_name(m.body_name)}")
        for m in meshes
        if m.body_id and poses.moving[m.body_id]
    ]
    groups = lay.joint_groups(ep.embodiment, True)
    series = [
        (f"{lay.JOINTS}/{g.key}/{j.name}/{kind}", values, j.index)
        for g in groups
        for j in g.joints
        for kind, values in (
            ("measured", (ep.arm if g.arm else ep.joints).values),
            ("command", (ep.arm_commands if g.arm else ep.commands).values),
        )
    ]
    quats = xyzw(poses.quat_wxyz)
    cloud, hand, skeleton = 0, 0, skeleton_strips()
    assert ep.points is not None and ep.operator is not None and ep.operator.wrist is not None
    for k, tk in enumerate(t):
        rec.set_time(lay.TIME, duration=tk)
        rec.set_time(lay.FRAME, sequence=k)
        for b, entity in moving:
            rec.log(entity, rr.Transform3D(translation=poses.position[k, b], quaternion=quats[k, b]))
        for entity, values, i in series:
            rec.log(entity, rr.Scalars(values[k, i]))
        for entity, pose in (
            (lay.EE_POSE, ep.ee_pose),
            (lay.EE_TARGET, ep.ee_target),
            (lay.OBJECT_POSE, ep.object_pose),
        ):
            assert pose is not None
            rec.log(entity, rr.Transform3D(translation=pose.position[k], quaternion=xyzw(pose.quat_wxyz[k])))
        while cloud < len(ep.points.t) and ep.points.t[cloud] <= tk + 1e-9:
            rec.log(lay.OBJECT_POINTS, rr.Points3D(ep.points.values[cloud]))
            cloud += 1
        while hand < len(ep.operator.t) and ep.operator.t[hand] <= tk + 1e-9:
            w, kp = ep.operator.wrist[hand], ep.operator.keypoints[hand]
            rec.log(lay.OPERATOR_WRIST, rr.Transform3D(translation=w[:3, 3], mat3x3=w[:3, :3]))
            rec.log(lay.OPERATOR_KEYPOINTS, rr.Points3D(kp))
            rec.log(lay.OPERATOR_SKELETON, rr.LineStrips3D(kp[skeleton]))
            hand += 1
    for note in ep.notes:
        rec.set_time(lay.TIME, duration=note.t)
        rec.log(lay.EVENTS, rr.TextLog(note.text, level=note.level))
    rec.flush()
    seconds = time.perf_counter() - start
    rec.disconnect()
    return seconds


def time_mcap_read(ep: VizEpisode, folder: Path) -> dict[str, Any]:
    """Write ``ep`` as MCAP, then time ``load_mcap_episode`` (EpisodeReader decoding)."""
    from handroid_data.episode_writer import EpisodeMetadata, EpisodeWriter
    from handroid_data.viz.episode import load_mcap_episode

    path = folder / "benchmark.mcap"
    meta = EpisodeMetadata(embodiment="hand", task="benchmark", object="mug", source="synthetic", seed=0)
    assert ep.arm is not None and ep.commands is not None and ep.arm_commands is not None
    assert ep.ee_pose is not None and ep.object_pose is not None and ep.points is not None
    assert ep.operator is not None and ep.operator.wrist is not None
    with EpisodeWriter(path, meta) as w:
        for k, tk in enumerate(ep.joints.t):
            w.log_joint_states(tk, ep.joints.values[k], np.zeros(27), np.zeros(27))
            w.log_joint_commands(tk, ep.commands.values[k])
            w.log_arm_joint_states(tk, ep.arm.values[k], np.zeros(7), np.zeros(7))
            w.log_arm_joint_commands(tk, ep.arm_commands.values[k])
            w.log_pose("/ee/pose", tk, ep.ee_pose.position[k], ep.ee_pose.quat_wxyz[k])
            w.log_pose("/object/pose", tk, ep.object_pose.position[k], ep.object_pose.quat_wxyz[k])
        for k, tk in enumerate(ep.points.t):
            w.log_points(tk + 1e-4, ep.points.values[k])
        for k, tk in enumerate(ep.operator.t):
            w.log_operator_hand(tk + 2e-4, ep.operator.keypoints[k], ep.operator.wrist[k], True)
    start = time.perf_counter()
    loaded = load_mcap_episode(path)
    return {
        "seconds": time.perf_counter() - start,
        "frames": loaded.n_frames,
        "mb": path.stat().st_size / 1e6,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seconds", type=float, default=60.0, help="episode length (s)")
    parser.add_argument("--repeats", type=int, default=5, help="timed send_columns runs (median)")
    parser.add_argument("--per-frame-repeats", type=int, default=1, help="timed per-frame runs (median)")
    parser.add_argument("--mcap", action="store_true", help="also time reading the episode from MCAP")
    parser.add_argument("--out", type=Path, default=RESULTS)
    args = parser.parse_args()

    ep = make_episode(args.seconds)
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        log_columns(make_episode(1.0), folder / "warmup.rrd")  # lazy imports, mesh cache, rerun init
        columns = [log_columns(ep, folder / f"columns{i}.rrd") for i in range(args.repeats)]
        per_frame = [log_per_frame(ep, folder / f"per_frame{i}.rrd") for i in range(args.per_frame_repeats)]
        sizes = {"columns_mb": (folder / "columns0.rrd").stat().st_size / 1e6}
        sizes["per_frame_mb"] = (folder / "per_frame0.rrd").stat().st_size / 1e6
        mcap = time_mcap_read(ep, folder) if args.mcap else None
    col_med, frame_med = statistics.median(columns), statistics.median(per_frame)
    result: dict[str, Any] = {
        "episode_seconds": args.seconds,
        "robot_frames": ep.n_frames,
        "rates_hz": {"joints_poses": RATE_HZ, "cloud": CLOUD_HZ, "operator": HAND_HZ},
        "send_columns": {"median_s": col_med, "runs_s": columns, "real_time_factor": args.seconds / col_med},
        "per_frame_log": {
            "median_s": frame_med,
            "runs_s": per_frame,
            "real_time_factor": args.seconds / frame_med,
        },
        "speedup": frame_med / col_med,
        "rrd": sizes,
        "mcap_read": mcap,
        "target": "60 s episode logged in <= 2 s (>= 30x real time)",
        "meets_target": col_med <= args.seconds / 30.0,
        "platform": {
            "python": platform.python_version(),
            "machine": platform.machine(),
            "rerun": rr.__version__,
        },
    }
    args.out.parent.mkdir(parents=True, exist_ok=True)
    tmp_out = args.out.with_suffix(".json.tmp")
    tmp_out.write_text(json.dumps(result, indent=2) + "\n")
    tmp_out.replace(args.out)
    print(
        f"viz logging, {args.seconds:g} s episode ({ep.n_frames} frames): "
        f"send_columns median {col_med:.3f} s "
        f"({args.seconds / col_med:.0f}x real time), per-frame rr.log median {frame_med:.2f} s "
        f"({args.seconds / frame_med:.1f}x real time); send_columns {frame_med / col_med:.0f}x faster"
        + (f"; MCAP read {mcap['seconds']:.2f} s" if mcap else "")
        + f" -> {args.out}"
    )


if __name__ == "__main__":
    main()
