"""Every ``handroid`` subcommand on bad input (issue 27): a missing input, a file of the wrong
kind, an out-of-range number, a malformed option value, an existing output where a new one is
expected. Each must end in a clear one-line error (non-zero exit status, no traceback) that names
the offending flag or path, before any work is done: nothing under the test's folder is created,
changed or removed.

The subcommands are read from the parser, so a new one fails
:func:`test_every_subcommand_has_bad_input_cases` until it has cases here. Each case is run
in-process through :func:`handroid_data.cli.main`; every input fails at validation, before any
training or simulation.
"""

from __future__ import annotations

import argparse
import dataclasses
import hashlib
import json
import shlex
import shutil
import traceback
from dataclasses import dataclass
from pathlib import Path

import pytest

from handroid_data.cli import COMMANDS, build_parser, main

REPO = Path(__file__).resolve().parents[1]
KINDS = ("missing", "wrong-kind", "range", "malformed", "exists")


def leaf_commands() -> list[str]:
    """Every runnable ``handroid`` command line prefix (``eval velocity``, ``viz``, ...), from the
    parser itself."""
    leaves: list[str] = []

    def walk(parser: argparse.ArgumentParser, words: tuple[str, ...]) -> None:
        subs = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
        if not subs:
            leaves.append(" ".join(words))
        for action in subs:
            for name, sub in action.choices.items():
                walk(sub, (*words, name))

    for name in COMMANDS:
        top = build_parser([name])._subparsers._group_actions[0].choices[name]
        walk(top, (name,))
    return leaves


@dataclass(frozen=True)
class Case:
    """One bad command line: ``args`` after ``command``, with ``{placeholders}`` of
    :func:`inputs`; the error must name every string of ``names`` (formatted the same way)."""

    command: str
    kind: str
    args: str
    names: tuple[str, ...]


def case(command: str, kind: str, args: str, *names: str, xfail: str | None = None):
    """A :class:`Case` as a pytest parameter (``xfail``: why it fails today, strict)."""
    assert kind in KINDS, kind
    marks = [pytest.mark.xfail(strict=True, reason=xfail)] if xfail else []
    ident = f"{command.replace(' ', '-')}:{kind}:{args}"
    return pytest.param(Case(command, kind, args, names), marks=marks, id=ident)


CASES = [
    # demo
    case("demo", "exists", "--out {txt}", "--out", "{txt}"),
    # model
    case("model info", "malformed", "--embodiment robot", "--embodiment", "robot"),
    case("model check", "malformed", "--only nonsense", "--only", "nonsense"),
    case("model export", "malformed", "--force", "--force"),
    # mcap
    case("mcap info", "missing", "{missing}.mcap", "{missing}.mcap"),
    case("mcap info", "wrong-kind", "{txt}", "{txt}", "not an MCAP file"),
    case("mcap info", "wrong-kind", "{empty}", "{empty}"),
    case("mcap info", "malformed", "{episode} --topic-map nonsense", "nonsense", "topic map"),
    case("mcap info", "malformed", "{episode} --topic-map {yaml}", "{yaml}", "topic map"),
    case("mcap recover", "missing", "{missing}.mcap {new}.mcap", "{missing}.mcap"),
    case("mcap recover", "wrong-kind", "{txt} {new}.mcap", "{txt}", "not an MCAP file"),
    case("mcap recover", "exists", "{episode} {recorded}", "{recorded}", "already exists"),
    case("mcap recover", "exists", "{episode} {txt}/out.mcap", "{txt}", "expected a folder"),
    # sim
    case("sim", "range", "--seconds 0", "--seconds"),
    case("sim", "range", "--seconds -1", "--seconds"),
    case("sim", "range", "--rate 0", "--rate"),
    case("sim", "malformed", "--commands {txt}", "--commands", "only with --policy"),
    case("sim", "missing", "--policy {missing}", "{missing}"),
    case("sim", "wrong-kind", "--scene hand_fixed --policy {walk}", "--scene", "humanoid"),
    case("sim", "malformed", "--scene nowhere", "--scene", "nowhere"),
    case("sim", "exists", "--seconds 0.1 --out {recorded}", "--out", "{recorded}", "already exists"),
    case("sim", "exists", "--seconds 0.1 --out {txt}/x.mcap", "--out", "{txt}"),
    # record
    case("record teleop", "malformed", "--source nonsense --out {new}", "nonsense", "source"),
    case("record teleop", "missing", "--source replay:{missing}.npz --fast --out {new}", "{missing}.npz"),
    case("record teleop", "wrong-kind", "--source replay:{txt} --fast --out {new}", "{txt}"),
    case("record teleop", "range", "--source synthetic --seconds 1 --rate 0 --out {new}", "--rate"),
    case("record teleop", "range", "--source synthetic --seconds -1 --out {new}", "--seconds"),
    case("record teleop", "exists", "--source synthetic --seconds 1 --out {txt}", "--out", "{txt}"),
    # convert
    case("convert", "missing", "{missing}.mcap --out {new}", "{missing}.mcap"),
    case("convert", "wrong-kind", "{txt} --out {new} --no-progress", "{txt}", "not an MCAP file"),
    case("convert", "range", "{episode} --out {new} --fps 0", "--fps"),
    case("convert", "range", "{episode} --out {new} --max-gap-ms 0", "--max-gap-ms"),
    case("convert", "malformed", "{episode} --out {new} --topic-map nonsense", "nonsense", "topic map"),
    case("convert", "exists", "{episode} --out {kept}", "{kept}", "already exists"),
    case("convert", "exists", "{episode} --out {empty} --append", "{empty}", "--append"),
    # collect
    case("collect grasp", "range", "--per-object 0 --out {new}", "--per-object"),
    case("collect grasp", "malformed", "--objects nonsense --out {new}", "nonsense"),
    case("collect grasp", "exists", "--out {txt}", "--out", "{txt}"),
    case("collect grasp", "exists", "--out {collected}", "--out", "{collected}/dataset", "already exists"),
    # eval
    case("eval grasp", "missing", "--policy {missing} --out {new}", "--policy", "{missing}"),
    case("eval grasp", "wrong-kind", "--policy {empty} --out {new}", "{empty}", "config.json"),
    case("eval grasp", "wrong-kind", "--policy {bad_config} --out {new}", "{bad_config}/config.json"),
    case("eval grasp", "wrong-kind", "--policy {bad_weights} --out {new}", "{bad_weights}/model.safetensors"),
    case("eval grasp", "range", "--policy scripted --trials 0 --out {new}", "--trials"),
    case("eval grasp", "range", "--policy {grasp} --ddim-steps 0 --out {new}", "--ddim-steps"),
    case("eval grasp", "malformed", "--policy scripted --objects nonsense --out {new}", "nonsense"),
    case("eval grasp", "malformed", "--policy scripted --perturb foo --out {new}", "--perturb", "foo"),
    case("eval grasp", "malformed", "--policy scripted --perturb mass=2 --out {new}", "--perturb", "mass"),
    case("eval grasp", "range", "--policy scripted --perturb mass_scale=0 --out {new}", "mass_scale"),
    case("eval grasp", "malformed", "--policy scripted --object-scale 2 --out {new}", "--object-scale", "2"),
    case("eval grasp", "range", "--policy scripted --object-scale 1.2,0.8 --out {new}", "--object-scale"),
    case("eval grasp", "exists", "--policy scripted --trials 1 --objects wd40 --out {txt}", "--out", "{txt}"),
    case("eval track", "missing", "--policy {missing} --out {new}", "{missing}"),
    case("eval track", "wrong-kind", "--policy {grasp} --out {new}", "{grasp}", "tracking policy"),
    case("eval track", "wrong-kind", "--policy {walk} --reference {npz} --out {new}", "{npz}"),
    case(
        "eval track",
        "wrong-kind",
        "--policy {bad_track} --out {new}",
        "{bad_track}/policy.pt",
    ),
    case("eval track", "range", "--policy {walk} --episodes 0 --out {new}", "--episodes"),
    case("eval track", "exists", "--policy {walk} --episodes 1 --out {txt}", "--out", "{txt}"),
    case("eval velocity", "missing", "--policy {missing} --out {new}", "{missing}"),
    case("eval velocity", "exists", "--policy {walk} --out {txt}", "--out", "{txt}"),
    case("eval velocity", "wrong-kind", "--policy {walk} --out {new}", "{walk}/config.json", "velocity"),
    case(
        "eval velocity",
        "wrong-kind",
        "--policy {bad_velocity} --out {new}",
        "{bad_velocity}/policy.pt",
    ),
    case("eval velocity", "malformed", "--policy {walk} --commands 1,2 --out {new}", "--commands", "1,2"),
    case("eval velocity", "range", "--policy {walk} --episodes 0 --out {new}", "--episodes"),
    case("eval velocity", "range", "--policy {walk} --seconds 0 --out {new}", "--seconds"),
    case("eval reorient", "missing", "--policy {missing} --out {new}", "{missing}"),
    case("eval reorient", "exists", "--policy {walk} --out {txt}", "--out", "{txt}"),
    case("eval reorient", "wrong-kind", "--policy {walk} --out {new}", "{walk}/config.json", "reorientation"),
    case("eval reorient", "range", "--policy {walk} --episodes 0 --out {new}", "--episodes"),
    case("eval reorient", "range", "--policy {walk} --seconds 0 --out {new}", "--seconds"),
    # train
    case("train grasp", "missing", "--dataset {missing} --out {new}", "{missing}"),
    case("train grasp", "wrong-kind", "--dataset {txt} --out {new}", "{txt}", "LeRobot dataset"),
    case("train grasp", "wrong-kind", "--dataset {empty} --out {new}", "{empty}", "LeRobot dataset"),
    case("train grasp", "missing", "--dataset {empty} --init {missing} --out {new}", "--init", "{missing}"),
    case(
        "train grasp",
        "wrong-kind",
        "--dataset {empty} --init {bad_config} --out {new}",
        "--init",
        "{bad_config}/config.json",
    ),
    case("train grasp", "range", "--dataset {empty} --steps 0 --out {new}", "--steps"),
    case("train grasp", "range", "--dataset {empty} --batch-size 0 --out {new}", "--batch-size"),
    case("train grasp", "range", "--dataset {empty} --lr -1 --out {new}", "--lr"),
    case("train grasp", "range", "--dataset {empty} --n-obs 0 --out {new}", "--n-obs"),
    case("train grasp", "range", "--dataset {empty} --max-minutes 0 --out {new}", "--max-minutes"),
    case(
        "train grasp", "malformed", "--dataset {empty} --config nonsense --out {new}", "--config", "nonsense"
    ),
    case("train grasp", "exists", "--dataset {empty} --out {txt}", "--out", "{txt}"),
    case("train track", "missing", "--reference {missing}.npz --out {new}", "{missing}.npz"),
    case("train track", "wrong-kind", "--reference {npz} --out {new}", "{npz}", "reference motion"),
    case("train track", "wrong-kind", "--reference {txt} --out {new}", "{txt}", "reference motion"),
    case("train track", "wrong-kind", "--reference {walk_ref} --task-config {json} --out {new}", "{json}"),
    case(
        "train track",
        "wrong-kind",
        "--reference {walk_ref} --task-config {list_json} --out {new}",
        "{list_json}",
    ),
    case("train track", "missing", "--reference {walk_ref} --out {new} --resume", "{new}", "resume"),
    case("train track", "range", "--reference {walk_ref} --envs 0 --out {new}", "--envs"),
    case("train track", "range", "--reference {walk_ref} --iterations 0 --out {new}", "--iterations"),
    case("train track", "range", "--reference {walk_ref} --physics-dt 0 --out {new}", "--physics-dt"),
    case("train track", "exists", "--reference {walk_ref} --out {txt}", "--out", "{txt}"),
    case("train velocity", "range", "--envs 0 --out {new}", "--envs"),
    case("train velocity", "range", "--iterations -1 --out {new}", "--iterations"),
    case("train velocity", "missing", "--task-config {missing}.json --out {new}", "{missing}.json"),
    case("train velocity", "wrong-kind", "--task-config {json} --out {new}", "{json}", "not JSON"),
    case("train velocity", "missing", "--out {new} --resume", "{new}", "resume"),
    case("train velocity", "exists", "--envs 1 --iterations 1 --out {txt}", "--out", "{txt}"),
    case("train reorient", "range", "--envs 0 --out {new}", "--envs"),
    case("train reorient", "range", "--iterations -1 --out {new}", "--iterations"),
    case("train reorient", "range", "--torch-threads -1 --out {new}", "--torch-threads"),
    case("train reorient", "missing", "--task-config {missing}.json --out {new}", "{missing}.json"),
    case("train reorient", "wrong-kind", "--task-config {json} --out {new}", "{json}", "not JSON"),
    case("train reorient", "missing", "--out {new} --resume", "{new}", "resume"),
    case("train reorient", "exists", "--envs 1 --iterations 1 --out {txt}", "--out", "{txt}"),
    case("train distill", "missing", "--dataset {missing} --out {new}", "{missing}"),
    case("train distill", "wrong-kind", "--dataset {empty} --out {new}", "{empty}", "distill collect"),
    case("train distill", "wrong-kind", "--dataset {txt} --out {new}", "{txt}"),
    case("train distill", "wrong-kind", "--dataset {empty} --student {json} --out {new}", "{json}"),
    case("train distill", "range", "--dataset {empty} --dagger-rounds -1 --out {new}", "--dagger-rounds"),
    case("train distill", "range", "--dataset {empty} --dagger-episodes 0 --out {new}", "--dagger-episodes"),
    case("train distill", "range", "--dataset {empty} --dagger-seconds 0 --out {new}", "--dagger-seconds"),
    case("train distill", "exists", "--dataset {empty} --out {trained}", "{trained}", "holds a student"),
    case("train distill", "exists", "--dataset {empty} --out {txt}", "--out", "{txt}"),
    # distill
    case("distill collect", "missing", "--teacher {missing} --episodes 1 --out {new}", "{missing}"),
    case(
        "distill collect",
        "wrong-kind",
        "--teacher {walk} --episodes 1 --out {new}",
        "{walk}/config.json",
        "velocity",
    ),
    case(
        "distill collect",
        "wrong-kind",
        "--teacher {bad_velocity} --episodes 1 --out {new}",
        "{bad_velocity}/policy.pt",
    ),
    case("distill collect", "range", "--teacher {walk} --episodes 0 --out {new}", "--episodes"),
    case("distill collect", "range", "--teacher {walk} --episodes 1 --seconds 0 --out {new}", "--seconds"),
    case(
        "distill collect",
        "exists",
        "--teacher {walk} --episodes 1 --out {collected}",
        "{collected}/dataset",
        "already exists",
    ),
    case("distill collect", "exists", "--teacher {walk} --episodes 1 --out {txt}", "--out", "{txt}"),
    # gait
    case("gait plan", "range", "--fps 0 --out {new}.npz", "--fps"),
    case("gait plan", "range", "--duration 0 --out {new}.npz", "--duration"),
    case("gait plan", "range", "--cycle 0 --out {new}.npz", "--cycle"),
    case("gait plan", "range", "--com-height -0.1 --out {new}.npz", "--com-height"),
    case("gait plan", "missing", "--footsteps {missing}.json --out {new}.npz", "{missing}.json"),
    case("gait plan", "wrong-kind", "--footsteps {json} --out {new}.npz", "{json}"),
    case("gait plan", "wrong-kind", "--footsteps {list_json} --out {new}.npz", "{list_json}", "footsteps[0]"),
    case("gait plan", "exists", "--out {txt}/walk.npz", "--out", "{txt}"),
    case("gait play", "missing", "{missing}.npz", "{missing}.npz"),
    case("gait play", "wrong-kind", "{npz}", "{npz}", "reference motion"),
    case("gait play", "wrong-kind", "{txt}", "{txt}", "reference motion"),
    case("gait play", "wrong-kind", "{empty}", "{empty}", "reference motion"),
    case("gait play", "missing", "{walk_ref} --policy {missing}", "{missing}"),
    case(
        "gait play",
        "wrong-kind",
        "{walk_ref} --policy {bad_track}",
        "{bad_track}/policy.pt",
    ),
    case("gait play", "malformed", "{walk_ref} --backend dynamixel", "--port"),
    case("gait play", "exists", "{walk_ref} --record {recorded}", "--record", "{recorded}"),
    case("gait play", "exists", "{walk_ref} --json {txt}/x.json", "--json", "{txt}"),
    # keyframe
    case("keyframe edit", "wrong-kind", "{json}", "{json}", "keyframe"),
    case("keyframe edit", "wrong-kind", "{txt}", "{txt}", "keyframe"),
    case("keyframe edit", "range", "{wave} --port -1", "--port"),
    case("keyframe edit", "range", "{wave} --port 70000", "--port"),
    case("keyframe play", "missing", "{missing}.json", "{missing}.json"),
    case("keyframe play", "wrong-kind", "{json}", "{json}", "keyframe"),
    case("keyframe play", "wrong-kind", "{empty}", "{empty}"),
    case("keyframe play", "range", "{rate0}", "{rate0}", "rate_hz"),
    case("keyframe play", "range", "{wave} --lead-in -1", "--lead-in"),
    case("keyframe play", "malformed", "{wave} --backend dynamixel", "--port"),
    case("keyframe play", "exists", "{wave} --out {txt}", "--out", "{txt}"),
    case("keyframe export", "missing", "{missing}.json --to reference --out {new}.npz", "{missing}.json"),
    case("keyframe export", "wrong-kind", "{json} --to mcap --out {new}.mcap", "{json}"),
    case("keyframe export", "range", "{wave} --to lerobot --fps 0 --out {new}", "--fps"),
    case("keyframe export", "malformed", "{wave} --to nonsense --out {new}", "--to", "nonsense"),
    case(
        "keyframe export", "exists", "{wave} --to reference --out {recorded}", "{recorded}", "already exists"
    ),
    # viz
    case("viz", "missing", "{missing}.mcap --save {new}.rrd", "{missing}.mcap"),
    case("viz", "wrong-kind", "{txt} --save {new}.rrd", "{txt}", "not an MCAP file"),
    case("viz", "wrong-kind", "{empty} --save {new}.rrd", "{empty}"),
    case("viz", "wrong-kind", "{junk_mcap} --save {new}.rrd", "{junk_mcap}", "--embodiment"),
    case("viz", "range", "{episode} --episode 5 --save {new}.rrd", "--episode"),
    case("viz", "malformed", "{episode} --topic-map nonsense --save {new}.rrd", "nonsense", "topic map"),
    case("viz", "exists", "{episode} --save {recorded}", "--save", "{recorded}"),
    case("viz", "exists", "{episode} --save {txt}/v.rrd", "--save", "{txt}"),
    # run
    case("run", "missing", "--policy {missing}", "{missing}"),
    case("run", "wrong-kind", "--policy {txt}", "{txt}", "policy folder"),
    case("run", "wrong-kind", "--policy {bad_config}", "{bad_config}/config.json"),
    case("run", "wrong-kind", "--policy {bad_weights}", "{bad_weights}/model.safetensors"),
    case("run", "wrong-kind", "--policy {bad_track}", "{bad_track}/policy.pt"),
    case(
        "run",
        "wrong-kind",
        "--policy {walk} --backend dynamixel --port {missing} --calibration {json}",
        "{json}",
    ),
    case("run", "range", "--policy {walk} --seconds 0 --fast", "--seconds"),
    case("run", "range", "--policy {walk} --seconds -1 --fast", "--seconds"),
    case("run", "malformed", "--policy {walk} --commands keyboard", "--commands"),
    case("run", "malformed", "--policy {walk} --backend dynamixel", "--port"),
    case("run", "malformed", "--policy {grasp} --object nonsense", "--object", "nonsense"),
    case(
        "run", "exists", "--policy {walk} --seconds 0.1 --fast --record {recorded}", "--record", "{recorded}"
    ),
    # calibrate
    case("calibrate", "missing", "--port {missing}-tty --out {new}.json", "{missing}-tty"),
    case("calibrate", "wrong-kind", "--port {txt} --out {new}.json", "{txt}", "serial port"),
    case("calibrate", "range", "--port {missing}-tty --baud 0 --out {new}.json", "baud"),
    case("calibrate", "exists", "--port {missing}-tty --out {empty}", "--out", "{empty}"),
    # task
    case("task long-horizon", "range", "--seed -1 --out {new}", "--seed", "-1"),
    case("task long-horizon", "malformed", "--seed one --out {new}", "--seed", "one"),
    case("task long-horizon", "exists", "--out {txt}", "--out", "{txt}", "expected a folder"),
    case("task long-horizon", "exists", "--out {txt}/run", "--out", "{txt}"),
    case("task long-horizon", "range", "--start-at dock --until push --out {new}", "--until", "push"),
    case("task long-horizon", "malformed", "--start-at fly --out {new}", "--start-at", "fly"),
    case("task long-horizon", "wrong-kind", "--grasp-policy {empty} --out {new}", "--grasp-policy"),
    case("task long-horizon-grasps", "range", "--episodes 0 --out {new}", "--episodes", "0"),
    case("task long-horizon-grasps", "range", "--seed -1 --out {new}", "--seed", "-1"),
    case("task long-horizon-grasps", "exists", "--out {txt}", "--out", "{txt}", "expected a folder"),
    case("eval long-horizon", "wrong-kind", "--grasp-policy {txt} --out {new}", "--grasp-policy", "{txt}"),
    case("eval long-horizon", "range", "--trials 0 --out {new}", "--trials", "0"),
    case("eval long-horizon", "range", "--seed -1 --out {new}", "--seed", "-1"),
    case("eval long-horizon", "malformed", "--start-at fly --out {new}", "--start-at", "fly"),
    case("eval long-horizon", "exists", "--out {txt}", "--out", "{txt}", "expected a folder"),
    # fake-bus
    case("fake-bus", "range", "--baud 0", "--baud"),
    case("fake-bus", "range", "--seconds -1", "--seconds"),
    case("fake-bus", "malformed", "--fault nonsense", "--fault", "nonsense"),
    case("fake-bus", "malformed", "--fault 0.5:nonsense --seconds 1", "--fault", "nonsense"),
    case("fake-bus", "malformed", "--fault '0.5:silent 99' --seconds 1", "--fault", "99"),
    case("fake-bus", "malformed", "--scene nowhere", "--scene", "nowhere"),
    case("fake-bus", "exists", "--seconds 1 --link {txt}", "--link", "{txt}"),
]

LEAVES = leaf_commands()


def test_every_subcommand_has_bad_input_cases() -> None:
    covered = {p.values[0].command for p in CASES}
    missing = [c for c in LEAVES if c not in covered]
    assert not missing, f"no bad-input case in tests/test_cli_bad_inputs.py for: handroid {missing}"


def inputs(root: Path) -> dict[str, str]:
    """The placeholders of :data:`CASES`: bad inputs written under ``root``, the repository's
    good ones (an episode, policies, a keyframe motion), and paths that do not exist."""
    root.mkdir()
    (root / "notes.txt").write_text("a note, not the file you want\n")
    (root / "junk.mcap").write_bytes(b"\x89MCAP0\r\n" + b"garbage after the magic " * 3)
    (root / "junk.npz").write_bytes(b"PK\x03\x04 not a zip archive")
    (root / "junk.json").write_text("{not json")
    (root / "list.json").write_text("[1, 2, 3]")
    (root / "junk.yaml").write_text("key: [unclosed")
    (root / "empty").mkdir()
    (root / "kept").mkdir()
    (root / "kept" / "keep.txt").write_text("kept")
    shutil.copy(REPO / "tests" / "data" / "format1_teleop.mcap", root / "recorded.mcap")
    (root / "collected" / "dataset").mkdir(parents=True)
    (root / "trained").mkdir()
    (root / "trained" / "student.pt").write_bytes(b"a trained student")
    walk = REPO / "assets" / "policies" / "track_walk"
    grasp = REPO / "assets" / "policies" / "grasp_diffusion"
    bad_config = root / "bad_config"  # a grasp checkpoint whose config is not JSON
    bad_config.mkdir()
    (bad_config / "config.json").write_text("{not json")
    (bad_config / "model.safetensors").write_bytes(b"not weights")
    bad_weights = root / "bad_weights"  # a grasp checkpoint's config, weights not safetensors
    bad_weights.mkdir()
    shutil.copy(grasp / "config.json", bad_weights / "config.json")
    (bad_weights / "model.safetensors").write_bytes(b"not weights")
    bad_track = root / "bad_track"  # a tracking policy folder whose weights are not a checkpoint
    bad_track.mkdir()
    for name in ("config.json", "reference.npz"):
        shutil.copy(walk / name, bad_track / name)
    (bad_track / "policy.pt").write_bytes(b"not a checkpoint")
    from envs.velocity_task import VelocityConfig

    bad_velocity = root / "bad_velocity"  # a velocity policy folder whose weights are not a checkpoint
    bad_velocity.mkdir()
    (bad_velocity / "config.json").write_text(json.dumps({"task": dataclasses.asdict(VelocityConfig())}))
    (bad_velocity / "policy.pt").write_bytes(b"not a checkpoint")
    wave = REPO / "assets" / "keyframes" / "wave.json"
    rate0 = {**json.loads(wave.read_text()), "rate_hz": 0}
    (root / "rate0.json").write_text(json.dumps(rate0))
    return {
        "txt": str(root / "notes.txt"),
        "junk_mcap": str(root / "junk.mcap"),
        "npz": str(root / "junk.npz"),
        "json": str(root / "junk.json"),
        "list_json": str(root / "list.json"),
        "yaml": str(root / "junk.yaml"),
        "empty": str(root / "empty"),
        "kept": str(root / "kept"),
        "recorded": str(root / "recorded.mcap"),
        "collected": str(root / "collected"),
        "trained": str(root / "trained"),
        "bad_config": str(bad_config),
        "bad_weights": str(bad_weights),
        "bad_track": str(bad_track),
        "bad_velocity": str(bad_velocity),
        "rate0": str(root / "rate0.json"),
        "missing": str(root / "missing"),
        "new": str(root / "new"),
        "episode": str(REPO / "tests" / "data" / "format1_teleop.mcap"),
        "walk": str(walk),
        "walk_ref": str(walk / "reference.npz"),
        "grasp": str(grasp),
        "wave": str(wave),
    }


def snapshot(root: Path) -> dict[str, str]:
    """Every file and folder below ``root``: its content's hash (``dir`` for a folder)."""
    return {
        str(p.relative_to(root)): "dir" if p.is_dir() else hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted(root.rglob("*"))
    }


@pytest.mark.parametrize("bad", CASES)
def test_bad_input_is_one_clear_error(bad: Case, tmp_path: Path, monkeypatch, capsys) -> None:
    if bad.command not in LEAVES:
        pytest.skip(f"handroid {bad.command} is not a subcommand here")
    paths = inputs(tmp_path / "in")
    monkeypatch.chdir(tmp_path)  # whatever a command writes in the working folder is seen too
    argv = [*bad.command.split(), *(w.format(**paths) for w in shlex.split(bad.args))]
    before = snapshot(tmp_path)
    try:
        status = main(argv)
    except SystemExit as exc:  # argparse's usage errors
        status = exc.code
    except Exception:
        pytest.fail(f"handroid {shlex.join(argv)} raised instead of reporting:\n{traceback.format_exc()}")
    captured = capsys.readouterr()
    output = captured.out + captured.err
    assert "Traceback" not in output, output
    assert status not in (0, None), f"exit status {status!r} for handroid {shlex.join(argv)}:\n{output}"
    for name in bad.names:
        assert name.format(**paths) in output, f"the error does not name {name.format(**paths)!r}:\n{output}"
    assert snapshot(tmp_path) == before, f"handroid {shlex.join(argv)} wrote or changed files:\n{output}"
