"""Bottle-grasp demonstrations in the long-horizon scene, as a LeRobot dataset for the diffusion
grasp policy (``handroid task long-horizon-grasps``).

One demonstration: the layout of a seed, the ``pick_place`` phase's nominal start (the re-docked
hand on the flange, the bottle where the layout puts it), the phase's scripted grasp (its steps
1-4: clear the floor, pre-grasp, advance, close, lift;
:func:`~policies.long_horizon.pick_place.scripted_grasp`) run as a one-phase program whose check
is :func:`~policies.long_horizon.pick_place.check_grasped` (the phase's own check after the
lift), recorded through the ordinary episode writer (source ``synthetic``: scripted, object
``bottle``): every control period's joint states and targets, the arm's, the
IMUs, the flange and bottle poses and the bottle's 512-point cloud
(``/points``, base frame, from :meth:`~envs.long_horizon_sim.LongHorizonSim.grasp_observation`),
and the success label. The episodes convert (``handroid convert``'s converter, 50 fps) into the
dataset ``handroid train grasp`` reads. World frame = arm base; m, s.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from functools import partial
from pathlib import Path

from envs.long_horizon_scene import LongHorizonLayout
from envs.long_horizon_sim import LongHorizonSim
from handroid_data.convert import ConversionReport, convert
from handroid_data.episode_writer import EpisodeMetadata, EpisodeWriter
from policies.long_horizon.pick_place import (
    SCRIPTED_GRASP_STEPS,
    PickPlaceConfig,
    check_grasped,
    scripted_grasp,
)
from policies.long_horizon.program import Phase, run_program
from policies.long_horizon.start_states import nominal_start

GRASP_TASK = "grasp the bottle with the re-docked hand and lift it"
"""The demonstrations' task text."""
REPO_ID = "local/handroid_long_horizon_grasp"


def grasp_phase(config: PickPlaceConfig) -> Phase:
    """The one-phase program of a demonstration: the scripted grasp, the cloud recorded."""
    seconds = sum(getattr(config, n) for n in SCRIPTED_GRASP_STEPS)
    return Phase(
        "grasp",
        GRASP_TASK,
        partial(check_grasped, lift=config.lift),
        seconds + 2.0,
        run=partial(scripted_grasp, config=config),
        settle_s=0.5,
        log_cloud=True,
    )


def record_grasp_demo(seed: int, path: Path, config: PickPlaceConfig | None = None) -> bool:
    """Record the demonstration on the layout of ``seed`` to the MCAP file ``path``; returns
    whether the bottle was lifted."""
    config = config or PickPlaceConfig()
    sim = LongHorizonSim(LongHorizonLayout.from_seed(seed), cloud_seed=seed)
    nominal_start(sim, "pick_place")
    meta = EpisodeMetadata(
        embodiment=sim.embodiment, task=GRASP_TASK, object="bottle", source="synthetic", seed=seed
    )
    with EpisodeWriter(path, meta) as writer:
        return run_program(sim, (grasp_phase(config),), writer).success


@dataclass(frozen=True)
class DemoCollection:
    """What :func:`collect_grasp_demos` did."""

    successes: int
    episodes: int
    seconds: float
    report: ConversionReport


def collect_grasp_demos(episodes: int, seed: int, out: Path) -> DemoCollection:
    """Record ``episodes`` demonstrations on the layouts of seeds ``seed``, ``seed + 1``, ... to
    ``out/episodes/seed_S.mcap`` and convert them into the LeRobot dataset ``out/dataset``
    (failures kept, labelled)."""
    folder = Path(out) / "episodes"
    folder.mkdir(parents=True, exist_ok=True)
    start = time.perf_counter()
    successes = 0
    for s in range(seed, seed + episodes):
        ok = record_grasp_demo(s, folder / f"seed_{s}.mcap")
        successes += ok
        print(f"seed {s}: {'lifted' if ok else 'FAILED'}", flush=True)
    seconds = time.perf_counter() - start
    report = convert([folder], Path(out) / "dataset", fps=50, repo_id=REPO_ID, progress=False)
    return DemoCollection(successes, episodes, seconds, report)
