"""Benchmark scripts given what a user has: the shipped checkpoints, without training logs."""

from __future__ import annotations

import importlib.util
import json
import shutil
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SHIPPED_GRASP = ROOT / "assets" / "policies" / "grasp_diffusion"


def _benchmark(name: str):
    spec = importlib.util.spec_from_file_location(f"benchmark_{name}", ROOT / "benchmarks" / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_grasp_benchmark_takes_the_shipped_checkpoint_without_its_loss_log(tmp_path, capsys):
    bench = _benchmark("grasp_policy")
    assert not (SHIPPED_GRASP / "loss.json").exists()  # what a fresh clone has
    figures = bench.training_figures(SHIPPED_GRASP, tmp_path / "results")
    assert figures["steps"] == 3000 and figures["final_loss"] > 0 and figures["episodes"] == 100
    assert "first_loss_mean50" not in figures
    assert any("no loss.json" in s for s in figures["skipped"]) and "skipped" in capsys.readouterr().out
    assert (tmp_path / "results" / "grasp_policy_loss.png").is_file()
    # A training folder with its log gives the loss means too.
    run = tmp_path / "run"
    shutil.copytree(SHIPPED_GRASP, run)
    (run / "loss.json").write_text(json.dumps({"loss": [1.0] * 50 + [0.5] * 100}))
    figures = bench.training_figures(run, tmp_path / "results")
    assert figures["steps"] == 150 and figures["first_loss_mean50"] == 1.0
    assert figures["final_loss_mean50"] == 0.5 and "skipped" not in figures
