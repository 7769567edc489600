"""``handroid eval long-horizon``: the per-phase summary against hand-made runs, the seeds, the
results file and the timeline plot."""

from __future__ import annotations

import json

import pytest

from handroid_data.cli import main
from policies.long_horizon.evaluate import summarize, trial_seeds
from policies.long_horizon.program import ProgramError


def _phase(name: str, success: bool, start: float, end: float) -> dict:
    reason = "done" if success else "why"
    return {"name": name, "success": success, "reason": reason, "start_s": start, "end_s": end}


def _run(seed: int, *phases: dict) -> dict:
    failed = next((p for p in phases if not p["success"]), None)
    return {
        "seed": seed,
        "success": failed is None,
        "reason": "every phase done" if failed is None else f"phase {failed['name']} failed",
        "failed_phase": None if failed is None else failed["name"],
        "phases": list(phases),
    }


def test_summary_counts_each_phase_given_the_previous_and_lists_the_failures() -> None:
    runs = [
        _run(1, _phase("dock", True, 0.5, 13.5), _phase("pick_place", True, 13.5, 20.5)),
        _run(2, _phase("dock", True, 0.5, 14.5), _phase("pick_place", False, 14.5, 44.5)),
        _run(3, _phase("dock", False, 0.5, 5.0)),
        _run(4, _phase("dock", True, 0.5, 13.5), _phase("pick_place", True, 13.5, 21.5)),
    ]
    s = summarize(runs, ("dock", "pick_place"))
    dock, place = s["phases"]["dock"], s["phases"]["pick_place"]
    assert (dock["attempted"], dock["succeeded"], dock["success_rate"]) == (4, 3, 0.75)
    assert dock["success_given_previous"] == 0.75 and dock["time_s"] == [13.0, 14.0, 4.5, 13.0]
    assert dock["mean_time_s_successful"] == pytest.approx(40.0 / 3, abs=1e-3)
    assert (place["attempted"], place["succeeded"], place["success_rate"]) == (3, 2, 0.5)
    assert place["success_given_previous"] == pytest.approx(2 / 3) and place["mean_time_s_successful"] == 7.5
    assert s["overall"] == {"succeeded": 2, "trials": 4, "success_rate": 0.5}
    assert s["failures"] == [
        {"seed": 2, "phase": "pick_place", "reason": "phase pick_place failed"},
        {"seed": 3, "phase": "dock", "reason": "phase dock failed"},
    ]
    only_dock = [_run(5, _phase("dock", False, 0.5, 1.0))]
    never = summarize(only_dock, ("dock", "pick_place"))["phases"]["pick_place"]
    assert never["attempted"] == 0 and never["success_given_previous"] is None


def test_trial_seeds_follow_the_first_and_bad_numbers_are_named() -> None:
    assert trial_seeds(10000, 3) == [10000, 10001, 10002]
    with pytest.raises(ProgramError, match=r"trials: expected an integer >= 1, got 0"):
        trial_seeds(10000, 0)
    with pytest.raises(ProgramError, match=r"seed: expected an integer >= 0, got -1"):
        trial_seeds(-1, 2)


@pytest.mark.slow
def test_the_cli_writes_results_and_a_timeline_for_held_out_layouts(tmp_path, capsys) -> None:
    # pick_place from its start state: the scripted grasp, about 3 s of CPU a trial.
    out = tmp_path / "eval"
    argv = ["eval", "long-horizon", "--trials", "2", "--start-at", "pick_place", "--out", str(out)]
    argv += ["--record", "--grasp-policy", "scripted"]  # the policy's grasp: test_long_horizon_grasp.py
    code = main(argv)
    results = json.loads((out / "results.json").read_text())
    assert results["seeds"] == [10000, 10001] and results["held_out"] and results["per_phase_measurement"]
    assert list(results["phases"]) == ["pick_place"]
    done = results["overall"]["succeeded"]
    assert results["phases"]["pick_place"]["attempted"] == 2 and code == (0 if done == 2 else 1)
    assert len(results["failures"]) == 2 - done
    assert all(f["phase"] == "pick_place" for f in results["failures"])
    assert (out / "timeline.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert sorted(p.name for p in (out / "episodes").iterdir()) == ["seed_10000.mcap", "seed_10001.mcap"]
    printed = capsys.readouterr().out
    assert f"pick_place       {done}/2" in printed and f"overall          {done}/2" in printed
