"""Per-frame mink IK of gait plans, the reference it makes, open-loop playback and the CLI."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from envs.handroid_body import HIP_BODY
from envs.scenes import load_model
from handroid_data.cli import main
from handroid_data.reference_motion import ReferenceMotion, start_qpos
from handroid_data.spec import SPEC
from policies.gait.footsteps import GaitTiming
from policies.gait.gait_ik import reference_from_plan
from policies.gait.planner import GaitParameters, plan_gait
from policies.gait.playback import play_open_loop
from policies.gait.quality import plan_report, stance_slip

COMMANDS = {
    "forward": (0.1, 0.0, 0.0),
    "backward": (-0.08, 0.0, 0.0),
    "turn": (0.0, 0.0, 0.5),
    "sidestep": (0.0, 0.04, 0.0),
}
DURATION = 2.4  # s: 3 steps (2 moving, 1 closing) between the standing phases
BRISK = GaitParameters(timing=GaitTiming(cycle=0.72), step_height=0.02, crouch=0.0)
"""0.36 s steps, 2 cm lift, no crouch: the figures below are this gait's."""


@pytest.fixture(scope="module")
def model():
    return load_model("humanoid")


@pytest.fixture(scope="module")
def solved(model):
    out = {}
    for name, command in COMMANDS.items():
        plan = plan_gait(model, BRISK, command=command, duration=DURATION)
        reference, ik = reference_from_plan(model, plan)
        out[name] = (plan, ik, reference)
    return out


@pytest.mark.parametrize("name", list(COMMANDS))
def test_ik_follows_the_plan(model, solved, name):
    plan, ik, reference = solved[name]
    report = plan_report(plan, ik, reference, model)
    assert report.zmp_margin > 0.004
    assert report.com_error < 3e-3, f"{name}: CoM error {report.com_error * 1e3:.2f} mm"
    assert report.stance_slip <= 1e-3, f"{name}: stance slip {report.stance_slip * 1e3:.2f} mm"
    assert report.swing_error < 5e-3
    assert report.sole_tilt < math.radians(1.0)
    assert report.limit_violation == 0.0
    knees = [SPEC.index("m3_flex2"), SPEC.index("m4_flex2")]
    assert reference.joint_pos[:, knees].max() <= -0.15 + 1e-9  # the knees stay bent
    # The non-leg joints stay near their defaults (posture regularisation).
    arms = [SPEC.index(n) for n in ("m2_flex1", "m5_flex1", "m1_flex1")]
    drift = np.abs(reference.joint_pos[:, arms] - np.array(SPEC.default_pose("humanoid"))[arms])
    assert drift.max() < 0.05


def test_reference_matches_the_ik(model, solved):
    plan, ik, reference = solved["forward"]
    assert reference.fps == plan.fps and reference.num_frames == len(plan.times)
    assert reference.anchor_body == HIP_BODY and reference.body_names[0] == HIP_BODY
    # The first frame is the standing pose; start_qpos rebuilds the IK's configuration.
    np.testing.assert_allclose(start_qpos(model, reference, 0), ik.qpos[0], atol=1e-9)
    np.testing.assert_allclose(start_qpos(model, reference, 40), ik.qpos[40], atol=1e-9)
    foot = reference.body_index("m3_roll_link")
    lifted = reference.body_pos[:, foot, 2] - reference.body_pos[0, foot, 2]
    assert lifted.max() == pytest.approx(0.02, abs=2e-3)
    # The CoM goes forward by 2 steps (0.1 m/s x 0.36 s each) plus its start offset behind the
    # sole centres; the hip goes with it.
    offset = plan.start.left.xy[0] - plan.start.com[0]
    assert ik.com[-1, 0] - ik.com[0, 0] == pytest.approx(2 * 0.036 + offset, abs=1e-3)
    travel = reference.body_pos[-1, 0] - reference.body_pos[0, 0]
    assert travel[0] == pytest.approx(ik.com[-1, 0] - ik.com[0, 0], abs=2e-3) and abs(travel[1]) < 1e-3


def test_stance_slip_measures_the_displacement_within_one_contact():
    stance = np.array([[1, 1], [1, 1], [0, 1], [1, 1]], dtype=bool)
    pos = np.zeros((4, 2, 3))
    pos[2, 0] = [0.05, 0.0, 0.02]  # swinging: not counted
    pos[3, 0] = [0.05, 0.0, 0.0]  # a new contact starts here
    pos[3, 1] = [0.0, 0.002, 0.0]  # the right foot slid 2 mm during its contact
    assert stance_slip(stance, pos) == pytest.approx(0.002)


def test_open_loop_playback_reports_the_baseline(solved):
    plan, ik, reference = solved["forward"]
    result = play_open_loop(reference)
    assert result.simulated > 0.0
    assert result.fell == (result.time_to_fall is not None)
    assert result.planned_distance == pytest.approx(
        reference.body_pos[round(result.simulated * reference.fps), 0, 0] - reference.body_pos[0, 0, 0],
        abs=1e-4,
    )
    assert 0.0 < result.joint_rms < 0.5 and 0.0 < result.body_pos_rms < 0.3
    assert result.leg_joint_rms >= result.joint_rms * 0.5


def test_cli_plan_and_play(tmp_path, capsys):
    out, plot, js = tmp_path / "ref.npz", tmp_path / "plot.png", tmp_path / "play.json"
    code = main(["gait", "plan", "--duration", "2.4", "--out", str(out), "--plot", str(plot)])
    assert code == 0
    captured = capsys.readouterr()
    text = captured.out
    assert "T_ds 0.167 s, T_ss 0.333 s, 2 steps" in text and "ZMP margin" in text and "stance slip" in text
    assert "servo demands: peak joint speed" in text and "warning" not in captured.err
    assert plot.stat().st_size > 10_000 and plot.read_bytes()[:4] == b"\x89PNG"
    assert ReferenceMotion.load(out).num_frames == 121
    assert main(["gait", "play", str(out), "--backend", "sim", "--json", str(js)]) == 0
    text = capsys.readouterr().out
    assert "distance walked" in text and "time until fall" in text and "RMS joint error" in text
    assert set(json.loads(js.read_text())) >= {"distance", "time_to_fall", "joint_rms", "body_pos_rms"}


def test_cli_refuses_a_gait_the_robot_cannot_walk_unless_forced(tmp_path, capsys):
    out = tmp_path / "r.npz"
    brisk = ["--cycle", "0.72", "--step-height", "0.02", "--crouch", "0", "--duration", "2.4"]
    assert main(["gait", "plan", *brisk, "--out", str(out)]) == 2 and not out.exists()
    err = capsys.readouterr().err
    assert "error: refused" in err and "the servos cannot follow" in err and "m3_flex2" in err
    assert "feasible ranges" in err and "--cycle 0.8 .. 2 s" in err and "--force" in err
    # 5 m/s for a 0.33 m robot: the pendulum cannot keep the ZMP under the feet, the IK cannot follow.
    assert main(["gait", "plan", "--vx", "5", "--duration", "4", "--out", str(out)]) == 2 and not out.exists()
    err = capsys.readouterr().err
    assert "the pendulum's ZMP leaves the support polygon: ZMP margin -155" in err
    assert "the IK cannot follow the planned CoM" in err and "a stance foot slides" in err
    assert main(["gait", "plan", *brisk, "--out", str(out), "--force"]) == 0 and out.exists()
    assert "warning: written with --force although the servos cannot follow" in capsys.readouterr().err


def test_cli_reports_bad_input_without_traceback(tmp_path, capsys):
    bad = tmp_path / "bad.npz"
    np.savez(bad, fps=np.asarray(50.0))
    assert main(["gait", "play", str(bad)]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"handroid gait: error: {bad}: missing field(s)")
    assert main(["gait", "plan", "--duration", "1.0", "--out", str(tmp_path / "r.npz")]) == 2
    assert "duration: expected >= 1.733 s" in capsys.readouterr().err
    assert not (tmp_path / "r.npz").exists()
    with pytest.raises(SystemExit):
        main(["gait", "play", str(bad), "--backend", "real"])
