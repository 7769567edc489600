"""``handroid gait``: plan ZMP walking references and play them open-loop.

    handroid gait plan [--vx 0.05] [--vy 0] [--yaw-rate 0] [--duration 12] [--cycle 1.0]
                       [--ratio 2] [--step-height 0.01] [--crouch 0.02] [--com-height H] [--fps 50]
                       [--footsteps steps.json] --out ref.npz [--plot plot.png]
    handroid gait play ref.npz [--backend sim|dynamixel --port PORT] [--policy DIR] [--record EPISODE.mcap]
                       [--json result.json]

``plan`` runs the planner (footsteps, ZMP preview control, swing feet) and the per-frame mink
IK, prints the reference's checks (ZMP margins, CoM error, stance slip, swing error, joint
limits; :class:`policies.gait.quality.FeasibilityLimits`) and what it demands of the servos
(peak joint speed and torque against each servo's limits, :mod:`policies.gait.demands`), and
writes the reference motion. A reference that fails a check, or that a servo cannot follow, is
refused (exit status 2, nothing written) with the reasons and the feasible ranges
(:data:`policies.gait.quality.FEASIBLE_RANGES`), unless ``--force``.
``play`` commands the reference's joint positions open-loop through the servo model and
prints the distance walked, the time until a fall and the tracking errors; with ``--policy``
a trained tracking policy (``handroid train track``) closes the loop on the same reference;
``--record`` writes the rollout as an MCAP episode (source ``policy`` with a policy, else
``keyframe``: a played motion) that ``handroid viz`` and ``convert`` take. ``--backend dynamixel
--port PORT`` plays it on the real robot (or the bus emulator): first a 2 s move to the first
frame, then the frames at their rate through the safety layer; only what the robot measures is
reported (joint errors, the torso IMU's tilt).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import re
import sys
import tempfile
import time
from pathlib import Path

from envs.backends import add_backend_arguments
from handroid_data.errors import HandroidError, check_output

EXIT_INFEASIBLE = 2


def _range(flag: str) -> str:
    from policies.gait.quality import FEASIBLE_RANGES

    low, high, unit = FEASIBLE_RANGES[flag.replace("-", "_")]
    return f"{low:g} .. {high:g}" + (f" {unit}" if unit else "")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the ``handroid gait`` (plan / play) options to ``parser`` and set its ``run``.

    Args:
        parser: the subcommand's parser (from :func:`handroid_data.cli.build_parser`).
    """
    sub = parser.add_subparsers(dest="gait_command", metavar="ACTION", required=True)
    plan = sub.add_parser(
        "plan", help="plan a walking reference motion (.npz)", description="plan a walking reference"
    )
    plan.add_argument("--vx", type=float, default=0.05, help=f"forward velocity ({_range('vx')})")
    plan.add_argument("--vy", type=float, default=0.0, help=f"lateral velocity, + = left ({_range('vy')})")
    plan.add_argument(
        "--yaw-rate", type=float, default=0.0, help=f"turning rate, + = left ({_range('yaw-rate')})"
    )
    plan.add_argument("--duration", type=float, default=12.0, help="plan length incl. standing phases (s)")
    plan.add_argument("--cycle", type=float, default=1.0, help=f"gait cycle T_cyc ({_range('cycle')})")
    plan.add_argument(
        "--ratio", type=float, default=2.0, help=f"single/double-support ratio rho ({_range('ratio')})"
    )
    plan.add_argument(
        "--step-height", type=float, default=0.01, help=f"peak swing-foot height ({_range('step-height')})"
    )
    plan.add_argument(
        "--crouch",
        type=float,
        default=0.02,
        help=f"CoM this much lower than standing ({_range('crouch')}), unless --com-height",
    )
    plan.add_argument("--com-height", type=float, default=None, help="CoM height (m); default: the model's")
    plan.add_argument("--fps", type=float, default=50.0, help="reference frame rate (1/s)")
    plan.add_argument("--footsteps", type=Path, help="JSON footstep list instead of the velocity command")
    plan.add_argument("--out", type=Path, required=True, help="reference motion to write (.npz)")
    plan.add_argument("--plot", type=Path, help="also save the ZMP plot here (.png)")
    plan.add_argument("--force", action="store_true", help="write the reference even if it fails the checks")
    plan.set_defaults(run=_plan)

    play = sub.add_parser("play", help="play a reference open-loop", description="play a reference open-loop")
    play.add_argument("reference", type=Path, help="reference motion (.npz)")
    add_backend_arguments(play)
    play.add_argument("--policy", type=Path, help="tracking policy folder: play closed-loop")
    play.add_argument("--record", type=Path, help="also record the rollout as an MCAP episode here")
    play.add_argument("--json", type=Path, help="also write the figures as JSON here")
    play.set_defaults(run=_play)


def _as_option(message: str, args: argparse.Namespace) -> str:
    """``gait parameters: field 'com_height': ...`` as ``--com-height: ...`` (the flag typed)."""
    match = re.match(r"^[\w ]+: field '(\w+)': (.*)$", message, re.DOTALL)
    if match is None or not hasattr(args, match[1]):
        return message
    return f"--{match[1].replace('_', '-')}: {match[2]}"


def _plan(args: argparse.Namespace) -> int:
    from envs.scenes import load_model
    from policies.gait.demands import servo_demands
    from policies.gait.footsteps import GaitTiming, footsteps_from_json
    from policies.gait.gait_ik import reference_from_plan
    from policies.gait.planner import GaitParameters, plan_gait
    from policies.gait.plot import plot_zmp
    from policies.gait.quality import FEASIBLE_RANGES, plan_report

    check_output(args.out, "--out")
    if args.plot is not None:
        check_output(args.plot, "--plot")
    try:
        params = GaitParameters(
            timing=GaitTiming(cycle=args.cycle, ratio=args.ratio),
            step_height=args.step_height,
            com_height=args.com_height,
            crouch=args.crouch,
            fps=args.fps,
        )
    except HandroidError as exc:
        raise HandroidError(_as_option(str(exc), args)) from None
    steps = footsteps_from_json(args.footsteps) if args.footsteps is not None else None
    model = load_model("humanoid")
    start = time.perf_counter()
    plan = plan_gait(model, params, (args.vx, args.vy, args.yaw_rate), args.duration, footsteps=steps)
    reference, ik = reference_from_plan(model, plan, progress=True)
    elapsed = time.perf_counter() - start
    report = plan_report(plan, ik, reference, model)
    demands = servo_demands(model, reference)
    failures = report.failures() + demands.failures()
    if failures and not args.force:
        err = sys.stderr
        print(
            f"error: refused: the planned reference is not one the robot can walk ({report.line()})", file=err
        )
        for why in failures:
            print(f"  - {why}", file=err)
        ranges = ", ".join(f"--{k.replace('_', '-')} {_range(k)}" for k in FEASIBLE_RANGES)
        print(f"feasible ranges (each with the others at their defaults): {ranges}", file=err)
        print(f"nothing written to {args.out}; --force writes it anyway", file=err)
        return EXIT_INFEASIBLE
    reference.save(args.out)
    timing = params.timing
    print(
        f"T_ds {timing.double_support:.3f} s, T_ss {timing.single_support:.3f} s, "
        f"{len(plan.schedule.steps)} steps, h_com {plan.com_height:.4f} m"
    )
    if args.plot is not None:
        what = (
            "footsteps " + str(args.footsteps)
            if steps
            else f"vx {args.vx} m/s, vy {args.vy} m/s, yaw {args.yaw_rate} rad/s"
        )
        plot_zmp(plan, args.plot, title=f"Handroid ZMP gait: {what}", ik_com=ik.com)
        print(f"plot: {args.plot}")
    print(f"wrote {args.out}: {report.line()} ({elapsed:.1f} s)")
    print(f"servo demands: {demands.line()}")
    for why in failures:  # only with --force
        print(f"warning: written with --force although {why}", file=sys.stderr)
    return 0


def _play(args: argparse.Namespace) -> int:
    from handroid_data.reference_motion import ReferenceMotion
    from policies.gait.playback import play_open_loop

    if args.record is not None:
        check_output(args.record, "--record", new=True)  # a recording is never replaced
    if args.json is not None:
        check_output(args.json, "--json")
    reference = ReferenceMotion.load(args.reference)
    if args.backend != "sim":
        return _play_on_robot(args, reference)
    if args.policy is not None:
        return _play_closed_loop(args, reference)
    if args.record is not None:
        _record(args, reference, None)
    result = play_open_loop(reference, backend=args.backend)
    if args.json is not None:
        _write_json(
            args.json, {"reference": str(args.reference), "backend": args.backend, **result.to_dict()}
        )
    fall = "none" if result.time_to_fall is None else f"{result.time_to_fall:.2f} s"
    print(
        f"{args.reference} on {args.backend}: distance walked {result.distance:.3f} m "
        f"(planned {result.planned_distance:.3f} m), time until fall {fall}, "
        f"heading change {math.degrees(result.heading_change):.1f} deg "
        f"(planned {math.degrees(result.planned_heading_change):.1f} deg), "
        f"RMS joint error {result.joint_rms:.3f} rad (legs {result.leg_joint_rms:.3f} rad), "
        f"RMS body-position error {result.body_pos_rms * 1e3:.1f} mm"
    )
    return 0


def _play_closed_loop(args: argparse.Namespace, reference) -> int:
    import torch

    from policies.tracking.evaluate import run_episode
    from policies.tracking.policy import TrackingController, TrackingPolicy

    torch.set_num_threads(1)  # one robot, a small MLP: threads only contend
    controller = TrackingController(TrackingPolicy.load(args.policy), reference)
    result = _record(args, reference, controller) if args.record else run_episode(reference, controller)
    if args.json is not None:
        _write_json(
            args.json,
            {
                "reference": str(args.reference),
                "backend": args.backend,
                "policy": str(args.policy),
                **result.figures(),
            },
        )
    fall = "none" if result.time_to_fall is None else f"{result.time_to_fall:.2f} s"
    ratio = "-" if result.distance_ratio is None else f"{result.distance_ratio:.2f}"
    print(
        f"{args.reference} on {args.backend} with {args.policy}: time until fall {fall}, "
        f"distance ratio {ratio}, joint error {result.joint_error_rad:.3f} rad, "
        f"body-position error {result.body_pos_error_m * 1e3:.1f} mm (anchor frame)"
    )
    return 0


def _record(args: argparse.Namespace, reference, controller):
    """One rollout of ``reference`` (closed-loop with ``controller``, else open-loop) written
    to ``args.record`` as an MCAP episode; returns its :class:`EpisodeResult`."""
    from policies.tracking.evaluate import open_recording, run_episode

    source = "policy" if controller is not None else "keyframe"
    with open_recording(args.record, f"track {args.reference.name}", source) as writer:
        result = run_episode(reference, controller, writer=writer)
    print(f"recorded {args.record}")
    return result


def _play_on_robot(args: argparse.Namespace, reference) -> int:
    """The reference on the robot of ``--backend`` (open loop, or with ``--policy``)."""
    from envs.backends import robot_from_args
    from policies.gait.playback import play_on_robot

    robot = robot_from_args(args, "humanoid", reference.fps, embodiment="humanoid")
    try:
        if args.policy is not None:
            figures = _policy_on_robot(args, reference, robot)
        else:
            result = _open_loop_on_robot(args, reference, robot, play_on_robot)
            figures = result.to_dict()
            print(f"{args.reference} on {args.backend}: {result.line()}")
    finally:
        robot.close()
    if args.json is not None:
        _write_json(args.json, {"reference": str(args.reference), "backend": args.backend, **figures})
    return 0


def _open_loop_on_robot(args, reference, robot, play_on_robot):
    if args.record is None:
        return play_on_robot(reference, robot)
    from envs.backends import record_events
    from policies.tracking.evaluate import open_recording

    with open_recording(args.record, f"track {args.reference.name}", "keyframe") as writer:
        record_events(robot, writer, offset=robot.read_state().time)
        try:
            return play_on_robot(reference, robot, writer)
        finally:
            robot.close()
            robot.set_event_sink(None)


def _policy_on_robot(args, reference, robot) -> dict:
    import dataclasses

    import torch

    from policies.deploy import load_policy, run_policy

    torch.set_num_threads(1)
    loaded = load_policy(args.policy)
    if loaded.kind != "tracking":
        raise HandroidError(
            f"--policy: expected a tracking policy folder, {args.policy} is a {loaded.kind} policy"
        )
    loaded = dataclasses.replace(loaded, policy=dataclasses.replace(loaded.policy, motion=reference))
    if args.record is None:
        stats = run_policy(robot, loaded)
    else:
        from policies.tracking.evaluate import open_recording

        with open_recording(args.record, f"track {args.reference.name}", "policy") as writer:
            stats = run_policy(robot, loaded, writer=writer)
        print(f"recorded {args.record}")
    print(f"{args.reference} on {args.backend} with {args.policy}: {stats.line()}")
    return stats.summary()


def _write_json(path: Path, payload: dict) -> None:
    check_output(path, "--json")
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    with os.fdopen(fd, "w") as f:
        json.dump(payload, f, indent=2)
    os.replace(tmp, path)
