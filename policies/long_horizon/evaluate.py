"""``handroid eval long-horizon``: the task program over N held-out layouts, per-phase results.

Trial ``k`` (0-based) runs :func:`policies.long_horizon.phases.run_episode` on the layout of
seed ``seed + k`` (default ``seed`` 10000: the held-out ``EVAL_SEEDS`` 10000-10019 for up to 20
trials; seeds below 10000 are development layouts, flagged ``held_out: false``). Every trial
starts at ``start_at`` (default the first phase; another phase starts from its nominal start
state, a per-phase measurement: :mod:`policies.long_horizon.start_states`).

``results.json``: the settings and seeds; per phase ``attempted`` (trials that reached it),
``succeeded``, ``success_rate`` (succeeded / trials), ``success_given_previous`` (succeeded /
attempted: the previous phase succeeded), ``time_s`` (each attempt's simulated duration, s) and
the mean over the successful ones; ``overall`` (trials whose every phase run succeeded);
``failures`` (seed, phase, reason); ``trials`` (each run's phases with start and end, s of
simulation). ``timeline.png``: one row per trial, each phase a coloured bar against simulated
time, a failed phase hatched and outlined red (:func:`plot_timeline`).
"""

from __future__ import annotations

import json
from dataclasses import asdict
from pathlib import Path
from typing import Any

from envs.long_horizon_scene import EVAL_SEEDS
from handroid_data.atomic_file import atomic_output
from policies.long_horizon.phases import PHASE_NAMES, ProgramConfig, run_episode
from policies.long_horizon.program import ProgramError

DEFAULT_SEED = EVAL_SEEDS[0]
"""The first held-out layout seed (10000)."""
PHASE_COLOURS = {
    "switch_detach": "#4c72b0",
    "navigate": "#55a868",
    "push": "#c44e52",
    "dock": "#8172b2",
    "pick_place": "#ccb974",
}


def trial_seeds(seed: int, trials: int) -> list[int]:
    """The layout seeds of ``trials`` trials from ``seed``: ``seed``, ``seed + 1``, ..."""
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise ProgramError(f"seed: expected an integer >= 0, got {seed!r}")
    if isinstance(trials, bool) or not isinstance(trials, int) or trials < 1:
        raise ProgramError(f"trials: expected an integer >= 1, got {trials!r}")
    return [seed + k for k in range(trials)]


def summarize(runs: list[dict[str, Any]], phases: tuple[str, ...]) -> dict[str, Any]:
    """Per-phase counts, rates and times, the overall success and the failures of ``runs``
    (each ``{"seed": S, **RunResult.to_dict()}``) over the phases ``phases`` in order."""
    n = len(runs)
    per_phase: dict[str, Any] = {}
    for name in phases:
        outcomes = [p for r in runs for p in r["phases"] if p["name"] == name]
        done = [p for p in outcomes if p["success"]]
        times = [round(p["end_s"] - p["start_s"], 3) for p in outcomes]
        per_phase[name] = {
            "attempted": len(outcomes),
            "succeeded": len(done),
            "success_rate": len(done) / n if n else 0.0,
            "success_given_previous": len(done) / len(outcomes) if outcomes else None,
            "time_s": times,
            "mean_time_s_successful": (
                round(sum(p["end_s"] - p["start_s"] for p in done) / len(done), 3) if done else None
            ),
        }
    succeeded = sum(bool(r["success"]) for r in runs)
    failures = [
        {"seed": r["seed"], "phase": r["failed_phase"], "reason": r["reason"]}
        for r in runs
        if not r["success"]
    ]
    return {
        "phases": per_phase,
        "overall": {"succeeded": succeeded, "trials": n, "success_rate": succeeded / n if n else 0.0},
        "failures": failures,
    }


def plot_timeline(runs: list[dict[str, Any]], path: Path, title: str) -> None:
    """One row per trial (labelled by its seed), each phase a bar from its start to its end
    (s of simulation) in its colour; a failed phase hatched with a red outline and a red cross
    at its end."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Patch

    fig, ax = plt.subplots(figsize=(9, 0.4 * len(runs) + 1.6))
    for row, run in enumerate(runs):
        for p in run["phases"]:
            ax.barh(
                row,
                p["end_s"] - p["start_s"],
                left=p["start_s"],
                color=PHASE_COLOURS.get(p["name"], "grey"),
                edgecolor="black" if p["success"] else "red",
                hatch=None if p["success"] else "//",
                linewidth=0.6 if p["success"] else 1.5,
            )
            if not p["success"]:  # a failure at once has no length: mark where it happened
                ax.plot(p["end_s"], row, marker="x", color="red", markersize=9, mew=2)
    ax.set_yticks(range(len(runs)), [f"seed {r['seed']}" for r in runs])
    ax.invert_yaxis()
    ax.set_xlabel("simulated time (s)")
    ax.set_title(title)
    handles = [Patch(color=c, label=n) for n, c in PHASE_COLOURS.items()]
    handles.append(Patch(facecolor="white", edgecolor="red", hatch="//", label="failed"))
    ax.legend(handles=handles, loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=7)
    fig.tight_layout()
    with atomic_output(path, "wb") as f:
        fig.savefig(f, format="png", dpi=120)
    plt.close(fig)


def evaluate_long_horizon(
    trials: int,
    seed: int,
    out: Path,
    start_at: str | None = None,
    config: ProgramConfig | None = None,
    record: bool = False,
) -> dict[str, Any]:
    """Run the trials, write ``out/results.json`` and ``out/timeline.png`` (and with ``record``
    ``out/episodes/seed_S.mcap``); returns the results (module docstring)."""
    seeds = trial_seeds(seed, trials)
    if start_at is not None and start_at not in PHASE_NAMES:
        raise ProgramError(f"start_at: expected one of {list(PHASE_NAMES)}, got {start_at!r}")
    config = config or ProgramConfig()
    phases = PHASE_NAMES[PHASE_NAMES.index(start_at) if start_at else 0 :]
    out = Path(out)
    episodes = out / "episodes"
    if record:
        episodes.mkdir(parents=True, exist_ok=True)
    runs = []
    for s in seeds:
        path = episodes / f"seed_{s}.mcap" if record else None
        result, layout = run_episode(s, path, config, start_at=start_at)
        runs.append({"seed": s, "layout": asdict(layout), **result.to_dict()})
        print(f"seed {s}: {'ok' if result.success else 'FAIL'} {result.reason}", flush=True)
    payload = {
        "task": "long-horizon",
        "trials": trials,
        "seeds": seeds,
        "held_out": all(s in EVAL_SEEDS for s in seeds),
        "start_at": start_at or PHASE_NAMES[0],
        "per_phase_measurement": start_at not in (None, PHASE_NAMES[0]),
        "walker": str(config.walk.policy),
        "grasp_policy": str(config.pick_place.grasp_policy or "scripted"),
        **summarize(runs, phases),
        "trials_detail": runs,
    }
    with atomic_output(out / "results.json", "w") as f:
        json.dump(payload, f, indent=2)
    title = f"long-horizon, {trials} trial(s) from seed {seeds[0]}, start at {payload['start_at']}"
    plot_timeline(runs, out / "timeline.png", title)
    return payload


def results_lines(payload: dict[str, Any]) -> list[str]:
    """One line per phase and one for the whole: counts, conditional rates, mean times."""
    n = payload["trials"]
    lines = []
    for name, p in payload["phases"].items():
        given = "-" if p["success_given_previous"] is None else f"{p['success_given_previous']:.0%}"
        mean = "-" if p["mean_time_s_successful"] is None else f"{p['mean_time_s_successful']:.1f} s"
        lines.append(f"{name:<14} {p['succeeded']:>3}/{n} (given the previous: {given}), mean time {mean}")
    o = payload["overall"]
    lines.append(f"overall        {o['succeeded']:>3}/{n}")
    return lines
