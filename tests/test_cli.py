"""The ``handroid`` console script."""

import json
import subprocess
import sys

import pytest

from handroid_data.cli import COMMANDS, main
from handroid_data.spec import SPEC


def _run(*args):
    return subprocess.run([sys.executable, "-m", "handroid_data.cli", *args], capture_output=True, text=True)


def test_help_lists_every_subcommand():
    out = _run("--help")
    assert out.returncode == 0
    for name in COMMANDS:
        assert name in out.stdout


def test_model_info_json_is_the_whole_spec(capsys):
    assert main(["model", "info", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert [j["name"] for j in data["joints"]] == list(SPEC.joint_names)
    assert data["joints"][8]["type"] == "prismatic"


def test_model_info_table_names_roles_of_the_embodiment(capsys):
    assert main(["model", "info", "--embodiment", "hand"]) == 0
    out = capsys.readouterr().out
    assert "index_mcp_flexion" in out and "[held]" in out
    assert main(["model", "info", "--embodiment", "humanoid"]) == 0
    assert "left_knee_pitch" in capsys.readouterr().out


def test_model_check_prints_numbers_and_exits_zero(capsys):
    assert main(["model", "check", "--only", "joints", "mass_height", "switch"]) == 0
    out = capsys.readouterr().out
    assert "total mass" in out and "2.05" in out
    assert "0 failed" in out


def test_model_check_rejects_unknown_check(capsys):
    assert main(["model", "check", "--only", "nonsense"]) == 2


def test_sim_rollout_prints_a_summary(capsys):
    assert main(["sim", "--scene", "humanoid", "--seconds", "1"]) == 0
    assert "humanoid: 1.0 s simulated" in capsys.readouterr().out


def test_a_library_names_its_parameter_and_the_cli_the_flag(tmp_path, capsys) -> None:
    from handroid_data.cli import as_flag
    from handroid_data.convert import ConvertError, convert

    with pytest.raises(ConvertError, match=r"^fps: expected a positive integer, got 0$"):
        convert([str(tmp_path)], tmp_path / "ds", fps=0)
    (tmp_path / "x.mcap").write_bytes(b"")
    assert (
        main(["convert", str(tmp_path / "x.mcap"), "--out", str(tmp_path / "ds"), "--max-gap-ms", "0"]) == 2
    )
    assert "error: --max-gap-ms: expected a positive number, got 0.0" in capsys.readouterr().err
    assert as_flag("max_gap_ms: expected x", {"--max-gap-ms"}) == "--max-gap-ms: expected x"
    assert as_flag("inputs: expected x", {"--out"}) == "inputs: expected x"  # a positional stays
    assert as_flag("/a/file.mcap: bad", {"--out"}) == "/a/file.mcap: bad"
