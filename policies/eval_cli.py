"""``handroid eval``: grasp controllers on held-out object poses (``grasp``), tracking policies on
randomised held-out episodes beside open-loop playback (``track``), velocity policies under
constant commands (``velocity``), cube reorientation teachers (``reorient``), the long-horizon
task program over held-out layouts (``long-horizon``)."""

from __future__ import annotations

import argparse
from pathlib import Path

from envs.objects import OBJECTS
from policies.task_cli import add_grasp_policy_argument, program_config


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the ``handroid eval`` (grasp / track / velocity) options to ``parser`` and set its ``run``.

    Args:
        parser: the subcommand's parser (from :func:`handroid_data.cli.build_parser`).
    """
    sub = parser.add_subparsers(dest="eval_command", metavar="TASK", required=True)
    p = sub.add_parser("grasp", help="per-object success on held-out poses, in the paper's Table 1 format")
    p.add_argument(
        "--policy",
        required=True,
        help="'scripted' (the scripted teleop operator), a checkpoint folder (handroid train grasp) or "
        "a LeRobot policy folder (lerobot-train's output or checkpoints/STEP/pretrained_model)",
    )
    p.add_argument(
        "--mode",
        choices=["ensemble", "receding", "both"],
        default="both",
        help="deployment of a trained policy's action chunks (both: one result folder each; for a "
        "LeRobot policy the modes its type has)",
    )
    p.add_argument(
        "--ddim-steps", type=int, default=None, help="DDIM steps per chunk (default: the checkpoint's)"
    )
    p.add_argument(
        "--replan-every",
        type=int,
        default=1,
        help="ensemble: control steps between chunk predictions (default 1, every step)",
    )
    p.add_argument("--trials", type=int, default=10, help="trials per object")
    p.add_argument("--objects", default=None, help=f"comma-separated, default all: {','.join(OBJECTS)}")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--workers", type=int, default=2, help="parallel rollout processes")
    p.add_argument(
        "--perturb",
        default="none",
        help="PRESET (none, realistic), KEY=VALUE,... or PRESET,KEY=VALUE,...: pose-estimate error, "
        "latencies, object mass / friction, servo gains / torque (docs/grasp_robustness.md)",
    )
    p.add_argument(
        "--object-scale",
        default=None,
        metavar="LO,HI",
        help="scale each trial's object by a factor drawn from [LO, HI] (mass by its cube)",
    )
    p.add_argument("--record", action="store_true", help="write each rollout as an MCAP episode")
    p.add_argument("--out", type=Path, required=True)
    p.set_defaults(run=_eval)

    t = sub.add_parser(
        "track", help="a tracking policy vs open-loop playback on randomised held-out episodes"
    )
    t.add_argument("--policy", type=Path, required=True, help="policy folder (handroid train track --out)")
    t.add_argument("--reference", type=Path, default=None, help="reference to track (default: the policy's)")
    t.add_argument("--episodes", type=int, default=20)
    t.add_argument("--seed", type=int, default=0, help="evaluation seed (streams disjoint from training's)")
    t.add_argument("--nominal", action="store_true", help="nominal physics instead of the training's ranges")
    t.add_argument("--pushes", action="store_true", help="kick the torso as in training (default: no pushes)")
    t.add_argument("--record", action="store_true", help="write each rollout as an MCAP episode")
    t.add_argument("--out", type=Path, required=True)
    t.set_defaults(run=_eval_track)

    v = sub.add_parser("velocity", help="a velocity policy under constant commands on randomised episodes")
    v.add_argument("--policy", type=Path, required=True, help="policy folder (handroid train velocity --out)")
    v.add_argument(
        "--commands",
        default="0.2,0,0",
        help='commands "vx,vy,wz;..." (m/s, m/s, rad/s; heading frame), each run --episodes times',
    )
    v.add_argument("--episodes", type=int, default=5, help="episodes per command")
    v.add_argument("--seconds", type=float, default=20.0, help="episode length (s)")
    v.add_argument("--seed", type=int, default=0, help="evaluation seed (streams disjoint from training's)")
    v.add_argument("--nominal", action="store_true", help="nominal physics instead of the training's ranges")
    v.add_argument("--pushes", action="store_true", help="kick the torso as in training (default: no pushes)")
    v.add_argument("--record", action="store_true", help="write each rollout as an MCAP episode")
    v.add_argument("--out", type=Path, required=True)
    v.set_defaults(run=_eval_velocity)

    r = sub.add_parser(
        "reorient", help="a cube reorientation teacher or student on randomised held-out episodes"
    )
    r.add_argument(
        "--policy",
        type=Path,
        required=True,
        help="policy folder (handroid train reorient --out, or a student of handroid train distill)",
    )
    r.add_argument(
        "--teacher",
        type=Path,
        default=None,
        help="with a student: the teacher run on the same episodes (default: the one it names)",
    )
    r.add_argument("--episodes", type=int, default=50)
    r.add_argument("--seconds", type=float, default=20.0, help="episode length (s)")
    r.add_argument("--seed", type=int, default=0, help="evaluation seed (streams disjoint from training's)")
    r.add_argument("--nominal", action="store_true", help="nominal physics instead of the training's ranges")
    r.add_argument("--record", action="store_true", help="write each rollout as an MCAP episode")
    r.add_argument("--out", type=Path, required=True)
    r.set_defaults(run=_eval_reorient)

    h = sub.add_parser(
        "long-horizon", help="the long-horizon task program on held-out layouts: per-phase success and time"
    )
    h.add_argument("--trials", type=int, default=20, help="trials, on layout seeds S, S+1, ... (default 20)")
    h.add_argument(
        "--seed", type=int, default=10000, help="first layout seed (default 10000: the held-out 10000-10019)"
    )
    h.add_argument(
        "--start-at",
        choices=("switch_detach", "navigate", "push", "dock", "pick_place"),
        default=None,
        help="start every trial at this phase from its nominal start state (a per-phase measurement)",
    )
    h.add_argument(
        "--walker", type=Path, default=None, help="velocity policy or student folder (default: the shipped)"
    )
    h.add_argument("--record", action="store_true", help="write each trial as DIR/episodes/seed_S.mcap")
    h.add_argument("--out", type=Path, required=True, help="folder for results.json and timeline.png")
    add_grasp_policy_argument(h)
    h.set_defaults(run=_eval_long_horizon)


def _eval(args: argparse.Namespace) -> int:
    import dataclasses

    from envs.grasp_perturbation import PerturbationError, parse_perturbation, parse_scale_range
    from envs.objects import object_keys
    from policies.grasp_eval import evaluate
    from policies.grasp_policy.deployment import Deployment

    objects = object_keys(args.objects)
    perturbation = parse_perturbation(args.perturb)
    if args.object_scale is not None:
        if perturbation.object_scale != (1.0, 1.0):
            raise PerturbationError(
                f"--object-scale: expected it alone, got it and object_scale in --perturb {args.perturb!r}"
            )
        perturbation = dataclasses.replace(perturbation, object_scale=parse_scale_range(args.object_scale))
    if args.policy == "scripted":
        runs = [(None, args.out)]
    else:
        modes = _modes(args.policy) if args.mode == "both" else [args.mode]
        runs = [(m, args.out / m if args.mode == "both" else args.out) for m in modes]
    for mode, out in runs:
        mode = mode or "ensemble"
        evaluate(
            args.policy,
            objects,
            args.trials,
            args.seed,
            out,
            args.workers,
            args.record,
            Deployment(mode, args.ddim_steps, args.replan_every),
            perturbation,
        )
        print((out / "results.md").read_text())
        print(f"wrote {out / 'results.json'}, {out / 'results.md'}, {out / 'results.png'}")
    return 0


def _modes(policy: str) -> list[str]:
    """``--mode both``: both modes for a native checkpoint, those its type has for a LeRobot policy."""
    from policies.lerobot_grasp import modes, policy_folder

    if policy_folder(policy) is None:
        return ["ensemble", "receding"]
    found = modes(policy)
    if len(found) == 1:
        print(f"{policy}: a LeRobot policy without temporal ensembling: evaluating {found[0]} only")
    return found


def _eval_track(args: argparse.Namespace) -> int:
    import torch

    from envs.randomization import Randomization
    from policies.tracking_eval import evaluate_tracking, results_table

    torch.set_num_threads(1)  # one robot, a small MLP: threads only contend

    payload = evaluate_tracking(
        args.policy,
        args.episodes,
        args.seed,
        args.out,
        args.reference,
        args.record,
        Randomization.none() if args.nominal else None,
        args.pushes,
    )
    print(results_table(payload))
    print(f"wrote {args.out / 'results.json'}, results.md, joints.png, hip_path.png")
    return 0


def _eval_velocity(args: argparse.Namespace) -> int:
    import torch

    from envs.randomization import Randomization
    from handroid_data.errors import HandroidError
    from policies.velocity.evaluate import evaluate_velocity, parse_commands, results_table

    if args.episodes < 1 or not args.seconds > 0:
        raise HandroidError(
            f"--episodes, --seconds: expected >= 1 and > 0, got {args.episodes}, {args.seconds}"
        )
    torch.set_num_threads(1)  # one robot, a small MLP: threads only contend
    payload = evaluate_velocity(
        args.policy,
        parse_commands(args.commands),
        args.episodes,
        args.seconds,
        args.seed,
        args.out,
        Randomization.none() if args.nominal else None,
        args.pushes,
        args.record,
    )
    print(results_table(payload))
    print(f"wrote {args.out / 'results.json'}, velocity.png")
    return 0


def _eval_reorient(args: argparse.Namespace) -> int:
    import torch

    from envs.reorient_task import ReorientRandomization
    from handroid_data.errors import HandroidError
    from policies.reorient.evaluate import evaluate_reorient, results_line

    if args.episodes < 1 or not args.seconds > 0:
        raise HandroidError(
            f"--episodes, --seconds: expected >= 1 and > 0, got {args.episodes}, {args.seconds}"
        )
    torch.set_num_threads(1)  # one hand, a small MLP: threads only contend
    payload = evaluate_reorient(
        args.policy,
        args.episodes,
        args.seconds,
        args.seed,
        args.out,
        ReorientRandomization.none() if args.nominal else None,
        args.record,
        args.teacher,
    )
    print(results_line(payload))
    print(f"wrote {args.out / 'results.json'}, cube_yaw.png")
    return 0


def _eval_long_horizon(args: argparse.Namespace) -> int:
    from handroid_data.errors import check_output
    from policies.long_horizon.evaluate import evaluate_long_horizon, results_lines, trial_seeds
    from policies.long_horizon.program import ProgramError

    trial_seeds(args.seed, args.trials)  # bad numbers fail here, before anything is written
    out = check_output(args.out, "out", folder=True, error=ProgramError)
    config = program_config(args)  # before anything runs
    payload = evaluate_long_horizon(args.trials, args.seed, out, args.start_at, config, args.record)
    print("\n".join(results_lines(payload)))
    print(f"wrote {out / 'results.json'}, timeline.png")
    return 0 if payload["overall"]["succeeded"] == payload["trials"] else 1
