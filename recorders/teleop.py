"""The fixed-rate teleoperation loop: operator frames in, robot commands out, everything logged.

Each tick: take the newest operator frame; if it is fresh and valid, retarget the hand and
(with an arm) map the wrist and solve the arm IK; send the targets; step the robot; log every
canonical topic. A missing, invalid or stale frame (older than ``stale_after`` s), or a lost
connection, holds the last command and is counted; the transitions are logged as
``tracking_lost`` / ``tracking_resumed`` events. Hand commands never move a joint faster than
its servo's velocity limit (:func:`~recorders.command_filter.speed_limited`; the ticks where
that cut a command are counted). The summary line and the ``end`` event give the retargeting
residual per group (:data:`~recorders.retargeting.RESIDUAL_GROUPS`, robot scale, mm).

Clock: with ``realtime`` the loop sleeps to the tick times and reads the wall clock (late
ticks are counted); without it (simulation with a recorded or scripted operator) it runs as
fast as it can on simulated time: tick ``k`` happens at ``k / rate`` s, and robot states are
logged at the simulator's time (physics steps quantise it to within one step of the tick).
Either way sources and logs use seconds since the start.
"""

from __future__ import annotations

import signal
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from envs.robot import Robot, RobotState
from handroid_data.episode_sink import EpisodeSink
from recorders.command_filter import servo_speed_limits, speed_limited
from recorders.operator_frame import HandSource, OperatorFrame
from recorders.retargeting import RESIDUAL_GROUPS, Retargeter
from recorders.wrist_mapping import WristMapper

TickHook = Callable[[float, RobotState, "EpisodeSink | None"], None]
"""``on_tick(t, state, sink)``: called after each tick with the state logged at ``t`` (s) and the
loop's episode sink (``None`` when not recording); e.g. the grasp task logs the object there."""


@dataclass
class TeleopStats:
    """Counters and timings of a teleop run (:meth:`summary` is what the CLI prints).

    Args:
        ticks: control ticks run.
        late_ticks: ticks that started more than one period late (realtime only).
        held_ticks: ticks without a fresh valid frame: the last command was held.
        tracking_losses: times a tracked hand was lost (a held tick after a tracked one).
        speed_limited_ticks: ticks where a hand command was cut to the servos' speed.
        interrupted: whether the run was stopped (Ctrl-C) before its end.
        retarget_ms: retargeting time of each retargeted tick, ms.
        tick_ms: duration of each tick, ms.
        residual_mm: per retargeted tick, the retargeting residual of each keypoint group, mm.
        wall_s: wall-clock duration of the run, s.
    """

    ticks: int = 0
    late_ticks: int = 0  # ticks that started more than one period late (realtime only)
    held_ticks: int = 0  # ticks without a fresh valid frame: the last command was held
    tracking_losses: int = 0
    speed_limited_ticks: int = 0  # ticks where a hand command was cut to the servos' speed
    interrupted: bool = False
    retarget_ms: list[float] = field(default_factory=list)
    tick_ms: list[float] = field(default_factory=list)
    residual_mm: list[dict[str, float]] = field(default_factory=list)  # per group, per retargeted tick
    wall_s: float = 0.0

    def summary(self) -> dict[str, float]:
        """The run's figures as a JSON-ready dict: counters, median and p99 of the retargeting
        and tick times (ms), mean residual per keypoint group (mm), pinch ticks and ticks per s
        (NaN where nothing was measured)."""

        def pct(values: list[float], q: float) -> float:
            return float(np.percentile(values, q)) if values else float("nan")

        def mean(group: str) -> float:
            values = [r[group] for r in self.residual_mm if np.isfinite(r[group])]
            return float(np.mean(values)) if values else float("nan")

        return {
            "ticks": self.ticks,
            "late_ticks": self.late_ticks,
            "held_ticks": self.held_ticks,
            "tracking_losses": self.tracking_losses,
            "speed_limited_ticks": self.speed_limited_ticks,
            "retarget_ms_median": pct(self.retarget_ms, 50),
            "retarget_ms_p99": pct(self.retarget_ms, 99),
            "tick_ms_median": pct(self.tick_ms, 50),
            "tick_ms_p99": pct(self.tick_ms, 99),
            **{f"residual_mm_{g}": mean(g) for g in RESIDUAL_GROUPS},
            "pinch_ticks": sum(1 for r in self.residual_mm if np.isfinite(r["pinch"])),
            "ticks_per_s": self.ticks / self.wall_s if self.wall_s > 0 else float("nan"),
        }

    def line(self) -> str:
        """:meth:`summary` as the one line the CLI prints."""
        s = self.summary()
        return (
            f"{s['ticks']} ticks ({s['ticks_per_s']:.0f}/s), {s['late_ticks']} late, {s['held_ticks']} held "
            f"({s['tracking_losses']} tracking losses); retargeting {s['retarget_ms_median']:.2f} ms median, "
            f"{s['retarget_ms_p99']:.2f} ms p99; loop {s['tick_ms_median']:.2f} ms/tick median, "
            f"{s['tick_ms_p99']:.2f} ms p99; {s['speed_limited_ticks']} ticks cut to the servos' speed; "
            f"residual (robot scale, mean) fingers {s['residual_mm_fingers']:.1f} mm, finger pairs "
            f"{s['residual_mm_finger_pairs']:.1f} mm, thumb {s['residual_mm_thumb']:.1f} mm, pinches "
            + (f"{s['residual_mm_pinch']:.1f} mm ({s['pinch_ticks']} ticks)" if s["pinch_ticks"] else "none")
            + ("; interrupted" if self.interrupted else "")
        )


class TeleopLoop:
    """The loop of the module docstring.

    Args:
        source: Operator frames (Vision Pro, a replay, a script).
        robot: The robot the commands go to (simulated or real).
        retargeter: Operator hand keypoints -> the 20 hand joints' targets.
        wrist: The operator-wrist -> arm mapping and its IK; ``None``: no arm is driven.
        writer: Where every canonical topic and event is logged; ``None``: nothing recorded.
        rate_hz: Tick rate, 1/s.
        realtime: Sleep to the tick times (a live operator); else run on simulated time.
        stale_after: A frame older than this (s) holds the last command.
        on_tick: Called after each tick (see :data:`TickHook`).
    """

    def __init__(
        self,
        source: HandSource,
        robot: Robot,
        retargeter: Retargeter,
        wrist: WristMapper | None = None,
        writer: EpisodeSink | None = None,
        rate_hz: float = 30.0,
        realtime: bool = True,
        stale_after: float = 0.25,
        on_tick: TickHook | None = None,
    ):
        self.source, self.robot, self.retargeter, self.wrist, self.writer = (
            source,
            robot,
            retargeter,
            wrist,
            writer,
        )
        self.period = 1.0 / rate_hz
        self.speed_limits = servo_speed_limits()  # rad/s (m/s for the slides), spec order
        self.realtime, self.stale_after, self.on_tick = realtime, stale_after, on_tick
        self.stats = TeleopStats()

    def run(self, seconds: float | None = None, task: str = "") -> TeleopStats:
        """Run until ``seconds`` have passed, the source ends, or Ctrl-C (a clean end)."""
        robot, st = self.robot, self.stats
        state = robot.read_state()
        hand_cmd = np.array(state.position)
        arm_cmd = None if state.arm_position is None else np.array(state.arm_position)
        tracking, last_frame_t = False, None
        wall0 = time.perf_counter()
        t_start = state.time
        self._event(0.0, "start", task=task)
        n_ticks = None if seconds is None else int(round(seconds / self.period))
        now = 0.0
        # Ctrl-C sets a flag that the loop reads between ticks: a KeyboardInterrupt raised in the
        # middle of a tick could land inside the writer queue's lock and leave it held, and the
        # writer's close would then wait forever (a CI run once timed out waiting for an
        # interrupted recording to end; the cause was not confirmed). Off the main thread, where
        # no handler can be installed, the KeyboardInterrupt path remains.
        stop = threading.Event()
        previous = None
        if threading.current_thread() is threading.main_thread():
            previous = signal.signal(signal.SIGINT, lambda *_: stop.set())
        try:
            while n_ticks is None or st.ticks < n_ticks:
                if stop.is_set():
                    st.interrupted = True
                    break
                now = self._wait(st.ticks, wall0) if self.realtime else st.ticks * self.period
                tick0 = time.perf_counter()
                frame = self.source.poll(now)
                fresh = (
                    frame is not None
                    and frame.valid
                    and self.source.connected
                    and now - frame.t <= self.stale_after
                )
                if frame is not None and frame.t != last_frame_t:
                    self._log_operator(now, frame)
                    last_frame_t = frame.t
                if fresh:
                    wanted, arm_cmd = self._follow(now, frame, state, arm_cmd)
                    limited = speed_limited(hand_cmd, wanted, self.speed_limits, self.period)
                    st.speed_limited_ticks += int(not np.array_equal(limited, wanted))
                    hand_cmd = limited
                    if not tracking and st.ticks > 0:
                        self._event(now, "tracking_resumed")
                    tracking = True
                else:
                    st.held_ticks += 1
                    if tracking:
                        st.tracking_losses += 1
                        self._event(now, "tracking_lost", reason=self._why(frame, now))
                    tracking = False
                robot.command(hand_cmd, arm_cmd)
                self._log_command(now, hand_cmd, arm_cmd)
                state = robot.step()
                t_state = state.time - t_start if not self.realtime else time.perf_counter() - wall0
                self._log_state(t_state, state)
                if self.on_tick is not None:
                    self.on_tick(t_state, state, self.writer)
                st.tick_ms.append((time.perf_counter() - tick0) * 1000.0)
                st.ticks += 1
                if self.source.finished:
                    break
        except KeyboardInterrupt:
            st.interrupted = True
        finally:
            if previous is not None:
                signal.signal(signal.SIGINT, previous)
        st.wall_s = time.perf_counter() - wall0
        self._event(max(now, 0.0) + self.period, "end", interrupted=st.interrupted, **self._end_fields())
        return st

    # --- pieces of a tick ----------------------------------------------------------------

    def _wait(self, tick: int, wall0: float) -> float:
        due = tick * self.period
        now = time.perf_counter() - wall0
        if now < due:
            time.sleep(due - now)
            now = time.perf_counter() - wall0
        elif now - due > self.period:
            self.stats.late_ticks += 1
        return now

    def _follow(
        self, now: float, frame: OperatorFrame, state: RobotState, arm_cmd: np.ndarray | None
    ) -> tuple[np.ndarray, np.ndarray | None]:
        start = time.perf_counter()
        result = self.retargeter(frame)
        self.stats.retarget_ms.append((time.perf_counter() - start) * 1000.0)
        self.stats.residual_mm.append(result.residual_mm)
        if self.wrist is None or arm_cmd is None:
            return result.targets, arm_cmd
        if not self.wrist.engaged:
            self.wrist.engage(frame.wrist, state.arm_position)
            self._event(now, "engage")
        ik, pos, quat = self.wrist.solve(frame.wrist)
        if self.writer is not None:
            self.writer.log_pose("/ee/target", now, pos, quat)
        return result.targets, ik.q

    def _why(self, frame: OperatorFrame | None, now: float) -> str:
        if not self.source.connected:
            return "source disconnected"
        if frame is None:
            return "no frame yet"
        if not frame.valid:
            return "tracking invalid"
        return f"stale frame ({now - frame.t:.3f} s old)"

    def _end_fields(self) -> dict:
        s = self.stats.summary()
        keys = ("ticks", "late_ticks", "held_ticks", "tracking_losses", "speed_limited_ticks", "pinch_ticks")
        residual = {f"residual_mm_{g}": s[f"residual_mm_{g}"] for g in RESIDUAL_GROUPS}
        return {**{k: s[k] for k in keys}, **{k: round(v, 2) for k, v in residual.items() if np.isfinite(v)}}

    def _event(self, t: float, kind: str, **fields) -> None:
        if self.writer is not None:
            self.writer.log_event(t, kind, **fields)

    def _log_operator(self, t: float, frame: OperatorFrame) -> None:
        """Log a newly received frame, valid or not; non-finite values (a tracker dropout)
        cannot be stored and are logged as zeros with ``valid`` false."""
        if self.writer is None:
            return
        keypoints, wrist = frame.keypoints, frame.wrist
        if not (np.all(np.isfinite(keypoints)) and np.all(np.isfinite(wrist))):
            keypoints, wrist = np.zeros_like(keypoints), np.eye(4)
        self.writer.log_operator_hand(t, keypoints, wrist, frame.valid)

    def _log_command(self, t: float, hand_cmd: np.ndarray, arm_cmd: np.ndarray | None) -> None:
        if self.writer is None:
            return
        self.writer.log_joint_commands(t, hand_cmd)
        if arm_cmd is not None:
            self.writer.log_arm_joint_commands(t, arm_cmd)

    def _log_state(self, t: float, state: RobotState) -> None:
        w = self.writer
        if w is None:
            return
        w.log_joint_states(t, state.position, state.velocity, state.effort)
        if state.arm_position is not None:
            w.log_arm_joint_states(t, state.arm_position, state.arm_velocity, state.arm_effort)
            if self.wrist is not None:
                w.log_pose("/ee/pose", t, *self.wrist.ik.flange_pose(state.arm_position))
        for name, imu in state.imu.items():
            w.log_imu(name, t, imu.quat, imu.angular_velocity, imu.linear_acceleration)
