"""``handroid train``: the diffusion grasp policy on a Handroid LeRobot dataset (``grasp``), the
RL tracking policy on a reference motion (``track``), the velocity policy (``velocity``), the
cube reorientation teacher (``reorient``) and a student distilled from a teacher (``distill``)."""

from __future__ import annotations

import argparse
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from policies.rl_training import TrainSettings, TrainSummary


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the ``handroid train`` subcommands (grasp, track, velocity, reorient, distill) to ``parser``.

    Args:
        parser: the subcommand's parser (from :func:`handroid_data.cli.build_parser`).
    """
    sub = parser.add_subparsers(dest="train_command", metavar="TASK", required=True)
    p = sub.add_parser("grasp", help="diffusion policy: object cloud + proprioception -> action chunks")
    p.add_argument(
        "--dataset", type=Path, required=True, help="LeRobot dataset root (e.g. runs/grasp/dataset)"
    )
    p.add_argument("--out", type=Path, required=True, help="output folder: weights, config, loss curve")
    p.add_argument("--config", default="default", help="preset: default (PointNet++), light (PointNet), tiny")
    p.add_argument(
        "--init",
        type=Path,
        default=None,
        help="fine-tune this checkpoint folder (its config; --config is ignored)",
    )
    p.add_argument(
        "--action-space",
        choices=("flange", "joint"),
        default=None,
        help="arm targets as flange poses relative to the object, or as joint angles (default: the preset's)",
    )
    p.add_argument(
        "--n-obs",
        type=int,
        default=None,
        help="proprioceptive frames the policy sees (default: the preset's)",
    )
    p.add_argument(
        "--turn-augment",
        type=float,
        default=None,
        help="rad: turn each training window about the arm base's vertical axis by up to this "
        "(default: the preset's)",
    )
    p.add_argument(
        "--cloud-jitter",
        type=float,
        default=None,
        help="m: resample each training window's cloud (a bootstrap of its points) and jitter it by "
        "this (0: the recorded cloud; default: the preset's)",
    )
    p.add_argument(
        "--clock-frames",
        type=int,
        default=None,
        help="give the policy the episode's clock (control steps since the start, capped at this; "
        "0: none; default: the preset's)",
    )
    p.add_argument(
        "--task-loss-weight",
        type=float,
        default=None,
        help="weight of the auxiliary loss that names the task from the cloud feature "
        "(0: none; default: the preset's)",
    )
    p.add_argument(
        "--randomize",
        default=None,
        metavar="PRESET|KEY=VALUE,...",
        help="train under a grasp perturbation (as eval grasp --perturb): its pose-estimate error "
        "moves each window's cloud; physics, servo and latency errors enter through demonstrations "
        "recorded under them (handroid collect grasp --perturb)",
    )
    p.add_argument(
        "--radial-frame",
        action=argparse.BooleanOptionalAction,
        default=None,
        help="express each window turned about the arm base by the object's bearing (default: the preset's)",
    )
    p.add_argument("--steps", type=int, default=None, help="optimiser steps (default: the preset's)")
    p.add_argument("--lr", type=float, default=None, help="peak learning rate (default: the preset's)")
    p.add_argument("--batch-size", type=int, default=None)
    p.add_argument("--all-episodes", action="store_true", help="also train on episodes labelled failed")
    p.add_argument("--max-minutes", type=float, default=None, help="stop early and save after this long")
    p.add_argument("--resume", action="store_true", help="continue from OUT/checkpoints/last")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(run=_train)

    t = sub.add_parser("track", help="RL (PPO) tracking policy for a reference motion, in the batched env")
    t.add_argument(
        "--reference", type=Path, required=True, help="reference motion (.npz): gait plan / keyframe export"
    )
    t.add_argument(
        "--out", type=Path, required=True, help="output folder: policy, checkpoints, config, curve"
    )
    t.add_argument("--envs", type=int, default=256, help="simulated robots stepped together")
    t.add_argument(
        "--iterations", type=int, default=3000, help="PPO iterations (24 steps of every robot each)"
    )
    t.add_argument(
        "--physics-dt", type=float, default=None, help="physics step (s); default the scene's 2 ms"
    )
    t.add_argument(
        "--task-config",
        type=Path,
        default=None,
        help='JSON overriding task fields, e.g. {"rewards": {"body_pos": [1.0, 0.01]}} (default: the paper)',
    )
    t.add_argument("--resume", action="store_true", help="continue from OUT/checkpoints/last.pt")
    t.add_argument("--seed", type=int, default=0)
    t.add_argument("--no-progress", action="store_true", help="no progress bar")
    t.set_defaults(run=_train_track)

    v = sub.add_parser("velocity", help="RL (PPO) velocity-command policy, in the batched env")
    v.add_argument(
        "--out", type=Path, required=True, help="output folder: policy, checkpoints, config, curve"
    )
    v.add_argument("--envs", type=int, default=256, help="simulated robots stepped together")
    v.add_argument(
        "--iterations",
        type=int,
        default=None,
        help="PPO iterations (24 steps of every robot each; default 3000)",
    )
    v.add_argument(
        "--no-actor-imu",
        action="store_true",
        help="the actor does not see the torso IMU (gyro, projected gravity); the paper's actor",
    )
    v.add_argument(
        "--task-config",
        type=Path,
        default=None,
        help='JSON overriding task fields, e.g. {"gait_period": null} (no gait clock: the paper\'s actor)',
    )
    v.add_argument(
        "--curriculum",
        type=Path,
        default=None,
        help="JSON of stages, each training until an iteration with its task changes "
        "(policies/rl_curriculum.py; instead of --iterations and --task-config)",
    )
    v.add_argument("--resume", action="store_true", help="continue from OUT/checkpoints/last.pt")
    v.add_argument("--seed", type=int, default=0)
    v.add_argument("--no-progress", action="store_true", help="no progress bar")
    v.set_defaults(run=_train_velocity)

    r = sub.add_parser("reorient", help="RL (PPO) in-hand cube reorientation teacher, in the batched env")
    r.add_argument(
        "--out", type=Path, required=True, help="output folder: policy, checkpoints, config, curve"
    )
    r.add_argument("--envs", type=int, default=256, help="simulated hands stepped together")
    r.add_argument(
        "--iterations", type=int, default=1500, help="PPO iterations (24 steps of every hand each)"
    )
    r.add_argument(
        "--task-config",
        type=Path,
        default=None,
        help='JSON overriding task fields, e.g. {"goal_step_deg": 45, "rewards": {"fall": -50}}',
    )
    r.add_argument(
        "--torch-threads",
        type=int,
        default=0,
        help="threads of the PPO update (0: every CPU; 1 when another job shares the CPUs)",
    )
    r.add_argument("--resume", action="store_true", help="continue from OUT/checkpoints/last.pt")
    r.add_argument("--seed", type=int, default=0)
    r.add_argument("--no-progress", action="store_true", help="no progress bar")
    r.set_defaults(run=_train_reorient)

    d = sub.add_parser(
        "distill",
        help="a student on onboard signals from a teacher's dataset: behaviour cloning, then DAgger",
    )
    d.add_argument(
        "--dataset", type=Path, required=True, help="dataset of `handroid distill collect` (OUT/dataset)"
    )
    d.add_argument(
        "--student",
        type=Path,
        default=None,
        help="StudentConfig JSON (what it sees, size, epochs); fields not given: the teacher skill's",
    )
    d.add_argument("--out", type=Path, required=True, help="new folder: the student, bc/, dagger/, curve")
    d.add_argument("--dagger-rounds", type=int, default=0, help="DAgger rounds after behaviour cloning")
    d.add_argument("--dagger-episodes", type=int, default=20, help="student-driven episodes per round")
    d.add_argument("--dagger-seconds", type=float, default=20.0, help="length of each of those episodes (s)")
    d.add_argument(
        "--teacher", type=Path, default=None, help="teacher folder (default: the one the dataset names)"
    )
    d.add_argument("--seed", type=int, default=0)
    d.set_defaults(run=_train_distill)


def _train(args: argparse.Namespace) -> int:
    from handroid_data.errors import HandroidError
    from policies.grasp_policy.config import make_config
    from policies.grasp_policy.training import finetune_config, train

    if args.steps is not None and args.steps < 1:
        raise HandroidError(f"--steps: expected an integer >= 1, got {args.steps}")
    overrides: dict = {"seed": args.seed}
    if args.steps is not None:
        overrides["steps"] = args.steps
    if args.batch_size is not None:
        overrides["batch_size"] = args.batch_size
    if args.lr is not None:
        overrides["lr"] = args.lr
    if args.all_episodes:
        overrides["successful_only"] = False
    for flag, key in (
        ("--action-space", "action_space"),
        ("--n-obs", "n_obs"),
        ("--turn-augment", "turn_augment"),
        ("--cloud-jitter", "cloud_jitter"),
        ("--clock-frames", "clock_frames"),
        ("--task-loss-weight", "task_loss_weight"),
        ("--radial-frame", "radial_frame"),
    ):
        value = getattr(args, key)
        if value is not None:
            if args.init is not None:
                raise HandroidError(f"{flag}: expected none with --init (the checkpoint's is used)")
            overrides[key] = value
    if args.randomize is not None:
        overrides.update(_randomize_overrides(args.randomize))
    if args.init is not None:
        cfg = finetune_config(args.init, **overrides)
    else:
        cfg = make_config(args.config, **overrides)
    if args.max_minutes is not None and not args.max_minutes > 0:
        from handroid_data.errors import HandroidError

        raise HandroidError(f"--max-minutes: expected a positive number of minutes, got {args.max_minutes}")
    max_seconds = None if args.max_minutes is None else 60.0 * args.max_minutes
    summary = train(cfg, args.dataset, args.out, args.resume, not args.no_progress, max_seconds, args.init)
    print(summary.line())
    return 0


def _randomize_overrides(text: str) -> dict:
    """The grasp-config fields ``--randomize`` sets: the perturbation's pose-estimate error
    (drawn once per training window). The rest of a perturbation (its re-draw rate and
    latency, physics, servos, control latency) cannot act on recorded windows: a note names
    it, and a perturbation with no pose error is an error."""
    from envs.grasp_perturbation import parse_perturbation
    from handroid_data.errors import HandroidError

    perturbation = parse_perturbation(text, "--randomize")
    applied = ("pose_pos_mm", "pose_rot_deg")
    not_applied = sorted(k for k in perturbation.changes() if k not in applied)
    elsewhere = (
        f"{', '.join(not_applied)} act on the rollout, not on recorded windows: record the "
        f"demonstrations under them (handroid collect grasp --perturb {text})"
    )
    if not any(k in perturbation.changes() for k in applied):
        raise HandroidError(
            f"--randomize {text!r}: expected a pose-estimate error (pose_pos_mm, pose_rot_deg) to "
            "train under" + (f"; {elsewhere}" if not_applied else "")
        )
    if not_applied:
        print(f"--randomize: the pose-estimate error moves each training window's cloud; {elsewhere}")
    return {"pose_error_mm": perturbation.pose_pos_mm, "pose_error_deg": perturbation.pose_rot_deg}


def _train_track(args: argparse.Namespace) -> int:
    import dataclasses

    from envs.tracking_task import TrackingConfig
    from policies.rl_training import TrainSettings, task_overrides
    from policies.tracking.training import saved_task, train

    _check_sizes(args)
    base = TrackingConfig()
    if args.resume and (args.out / "config.json").is_file():
        base = saved_task(args.out)  # a resumed run goes on with its task (and --task-config's changes)
    task = base if args.task_config is None else task_overrides(args.task_config, base)
    if args.physics_dt is not None:
        task = dataclasses.replace(task, physics_dt=args.physics_dt)
    settings = TrainSettings(
        num_envs=args.envs,
        iterations=args.iterations,
        seed=args.seed,
        task=task,
    )
    summary = train(args.reference, args.out, settings, resume=args.resume, progress=not args.no_progress)
    print(summary.line())
    return 0


def _check_sizes(args: argparse.Namespace) -> None:
    from handroid_data.errors import HandroidError

    for flag, value in (("--envs", args.envs), ("--iterations", args.iterations)):
        if value is not None and value < 1:
            raise HandroidError(f"{flag}: expected an integer >= 1, got {value}")


def _train_distill(args: argparse.Namespace) -> int:
    from handroid_data.errors import HandroidError, read_json
    from policies.distill.dataset import dataset_skill
    from policies.distill.student import StudentConfig, StudentError
    from policies.distill.training import DaggerSettings, check_student_out, train_distill

    if args.dagger_rounds < 0:
        raise HandroidError(f"--dagger-rounds: expected an integer >= 0, got {args.dagger_rounds}")
    if args.dagger_episodes < 1:
        raise HandroidError(f"--dagger-episodes: expected an integer >= 1, got {args.dagger_episodes}")
    if not args.dagger_seconds > 0:
        raise HandroidError(f"--dagger-seconds: expected a positive number, got {args.dagger_seconds}")
    check_student_out(args.out)
    raw = None
    if args.student is not None:
        raw = read_json(args.student, "no such student configuration file", StudentError)
    skill, _ = dataset_skill(args.dataset)
    base = StudentConfig.for_skill(skill)
    cfg = base if raw is None else StudentConfig.from_dict(raw, str(args.student), base)
    dagger = DaggerSettings(args.dagger_rounds, args.dagger_episodes, args.dagger_seconds, args.seed)
    student = train_distill(args.dataset, cfg, args.out, dagger, args.teacher, args.seed)
    print(f"student in {args.out} ({student.record['wall_seconds']:.0f} s)")
    return 0


def _train_velocity(args: argparse.Namespace) -> int:
    from envs.velocity_task import VelocityConfig
    from policies.rl_training import TrainSettings, task_overrides
    from policies.velocity.training import saved_task, train

    def new_task() -> VelocityConfig:
        return VelocityConfig(actor_imu=not args.no_actor_imu)

    def run(out: Path, settings: TrainSettings, resume: bool) -> TrainSummary:
        return train(out, settings, resume=resume, progress=not args.no_progress)

    if args.curriculum is not None:
        return _train_curriculum(args, new_task, saved_task, run)
    args.iterations = 3000 if args.iterations is None else args.iterations
    _check_sizes(args)
    if args.resume and (args.out / "config.json").is_file():
        task = saved_task(args.out)
    else:
        task = new_task()
    if args.task_config is not None:
        task = task_overrides(args.task_config, task)
    settings = TrainSettings(num_envs=args.envs, iterations=args.iterations, seed=args.seed, task=task)
    print(run(args.out, settings, args.resume).line())
    return 0


def _train_curriculum(
    args: argparse.Namespace,
    new_task: Callable[[], Any],
    saved_task: Callable[[Path], Any],
    run: Callable[[Path, TrainSettings, bool], TrainSummary],
) -> int:
    """``--curriculum``: train ``args.out`` through the file's stages (``new_task``: a new run's
    task; ``saved_task``: a run folder's; ``run``: trains one stage)."""
    from handroid_data.errors import HandroidError
    from policies.rl_curriculum import read_curriculum, run_curriculum
    from policies.rl_training import TrainSettings

    for flag, value in (("--iterations", args.iterations), ("--task-config", args.task_config)):
        if value is not None:
            raise HandroidError(f"{flag}: the curriculum's stages set it; pass one or the other")
    _check_sizes(args)
    stages = read_curriculum(args.curriculum)
    settings = TrainSettings(num_envs=args.envs, iterations=stages[-1].until, seed=args.seed)
    summary = run_curriculum(args.out, stages, settings, new_task, saved_task, run, args.resume)
    print(summary.line() if summary else f"{args.out}: every stage of {args.curriculum} is trained already")
    return 0


def _train_reorient(args: argparse.Namespace) -> int:
    from envs.reorient_task import ReorientConfig
    from policies.reorient.training import saved_task, train
    from policies.rl_training import TrainSettings, task_overrides

    _check_sizes(args)
    task = saved_task(args.out) if args.resume and (args.out / "config.json").is_file() else ReorientConfig()
    if args.task_config is not None:
        task = task_overrides(args.task_config, task)
    if args.torch_threads < 0:
        from handroid_data.errors import HandroidError

        raise HandroidError(f"--torch-threads: expected an integer >= 0, got {args.torch_threads}")
    settings = TrainSettings(
        num_envs=args.envs,
        iterations=args.iterations,
        seed=args.seed,
        task=task,
        torch_threads=args.torch_threads,
    )
    summary = train(args.out, settings, resume=args.resume, progress=not args.no_progress)
    print(summary.line())
    return 0
