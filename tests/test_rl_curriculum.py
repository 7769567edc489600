"""Curricula: a velocity run trained in stages from one file, resumed in the stage it stopped
in, and the errors a bad curriculum file gets."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from handroid_data.cli import main
from policies.rl_curriculum import read_curriculum
from policies.rl_training import TrainingError, trained_iterations
from policies.velocity.training import saved_task


def _write(path, payload) -> None:
    path.write_text(json.dumps(payload))


def test_stages_change_the_task_where_they_begin_and_a_stopped_run_goes_on(tmp_path, capsys):
    _write(tmp_path / "penalty.json", {"rewards": {"termination": -5.0}})
    _write(tmp_path / "lateral.json", {"commands": {"vy": [-0.2, 0.2]}})
    curriculum = tmp_path / "curriculum.json"
    _write(
        curriculum,
        {
            "stages": [
                {"until": 2, "task_config": "penalty.json"},
                {"until": 3, "task_config": "lateral.json"},
            ]
        },
    )
    out = tmp_path / "run"
    # A run stopped inside the first stage (as a stop mid-session leaves it) ...
    args = ["train", "velocity", "--out", str(out), "--envs", "4", "--no-progress"]
    assert main([*args, "--iterations", "1", "--task-config", str(tmp_path / "penalty.json")]) == 0
    assert trained_iterations(out) == 1
    # ... goes on with --resume in that stage, then trains the next with its change.
    assert main([*args, "--curriculum", str(curriculum), "--resume"]) == 0
    assert trained_iterations(out) == 3
    config = json.loads((out / "config.json").read_text())
    assert [r["after_iteration"] for r in config["resumed"]] == [0, 1]
    assert "task" not in config["resumed"][0]  # the first stage's change was in force already
    assert config["resumed"][1]["task"]["commands"]["vy"] == [-0.2, 0.2]
    task = saved_task(out)
    assert task.rewards.termination == -5.0 and task.commands.vy == (-0.2, 0.2)
    assert [r["iteration"] for r in json.loads((out / "curve.json").read_text())] == [0, 1, 2]
    capsys.readouterr()
    assert main([*args, "--curriculum", str(curriculum), "--resume"]) == 0
    assert "every stage" in capsys.readouterr().out and trained_iterations(out) == 3
    # Without --resume a folder holding a run is refused, as for any training.
    assert main([*args, "--curriculum", str(curriculum)]) == 2
    assert "pass --resume to continue it" in capsys.readouterr().err
    assert main([*args, "--curriculum", str(curriculum), "--iterations", "5"]) == 2
    assert "--iterations: the curriculum's stages set it" in capsys.readouterr().err


@pytest.mark.parametrize(
    ("payload", "message"),
    [
        ({"stage": []}, "field 'stages': expected a non-empty list"),
        ({"stages": [{"until": 5}, {"until": 5}]}, r"stages\[1\]'.until: expected an integer above"),
        ({"stages": [{"until": 5, "task_config": "missing.json"}]}, "no such task configuration file"),
        ({"stages": [{"until": 5, "iterations": 3}]}, "expected an object with 'until' and 'task_config'"),
    ],
)
def test_a_bad_curriculum_file_is_named_with_its_field(tmp_path, payload, message):
    path = tmp_path / "curriculum.json"
    _write(path, payload)
    with pytest.raises(TrainingError, match=message):
        read_curriculum(path)
    with pytest.raises(TrainingError, match="no such curriculum file"):
        read_curriculum(tmp_path / "absent.json")


def test_the_shipped_teachers_curriculum_reads() -> None:
    path = Path(__file__).resolve().parents[1] / "assets" / "tasks" / "velocity_curriculum.json"
    stages = read_curriculum(path)
    assert [s.until for s in stages] == [900, 1900, 3000, 4000, 5000, 6000, 7000]
