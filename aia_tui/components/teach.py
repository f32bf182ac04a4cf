"""The teach screen: both camera views, who is in control, the episode's control timeline, round
progress and retraining, the stage scoreboard and the feedback counters, all live.

A timer polls the engine client about 30 times a second: ordered messages update the widgets,
the newest frame of each camera goes to its view (which encodes it in its own thread).
Terminals send no key releases, so each motion key press (and each key repeat) sends one move;
the engine latches it for a short dead-man time, so the arm stops soon after the key does.
"""

from __future__ import annotations

import statistics
import time
from dataclasses import asdict
from pathlib import Path

import numpy as np
from textual import work
from textual.app import ComposeResult
from textual.binding import Binding
from textual.containers import Horizontal, Vertical
from textual.screen import Screen
from textual.widgets import Footer, Static

from aia_engine.data.labels import Feedback, Source
from aia_engine.data.session import KEYBOARD_TEACHER as KEYBOARD
from aia_engine.protocol import (
    EpisodeDone,
    Error,
    EvalProgress,
    Finished,
    Hello,
    Log,
    Message,
    RoundDone,
    Status,
    Step,
    TrainProgress,
)
from aia_tui.components.camera import CameraView, FrameCanvas
from aia_tui.components.control import ControlBanner
from aia_tui.components.counters import CountersPanel
from aia_tui.components.fills_terminal import FillsTerminal
from aia_tui.components.learning import LossChart
from aia_tui.components.progress import RoundProgress
from aia_tui.components.scoreboard import StageScoreboard, percent
from aia_tui.components.timeline import ControlTimeline
from aia_tui.messages import LastFrames, SessionRead
from aia_tui.safe_text import markup_safe, one_line, plain
from aia_tui.sessions import SessionReadError, control_kind, load_playback, read_session

POLL_HZ = 30
PANEL_HZ = 8
EXPECT_S = 0.3  # how long a sent take-over/release outranks statuses of steps before it
# Success can exceed the last stages: an episode that first moved the wrong way misses "correct
# trajectory", so no later stage counts for it, yet it can still succeed (docs/tasks.md).
STAGES_NOTE = "a stage counts once all before it did · success: the task's own check"
REFUSAL_S = 2.0  # a held mark key in the operator's control is told why once per this time
SPEEDS = (1.0, 0.5, 0.25, 0.1)
SLOW_MOTION = 2  # m toggles between real time and SPEEDS[SLOW_MOTION]
MOTIONS = {
    "forward": ((1, 0, 0), 0), "back": ((-1, 0, 0), 0),
    "left": ((0, 1, 0), 0), "right": ((0, -1, 0), 0),
    "up": ((0, 0, 1), 0), "down": ((0, 0, -1), 0),
    "yaw_left": ((0, 0, 0), 1), "yaw_right": ((0, 0, 0), -1),
}


class TeachScreen(FillsTerminal, Screen):
    BINDINGS = [
        Binding("space", "take_over", "Take over", tooltip="Take over from the agent"),
        Binding("space", "hand_back", "Hand back", tooltip="Hand control back to the agent"),
        Binding("w,up", "move('forward')", "Forward", show=False, tooltip="Move forward (+x)"),
        Binding("s,down", "move('back')", "Back", show=False, tooltip="Move back (-x)"),
        Binding("a,left", "move('left')", "Left", show=False, tooltip="Move left (+y)"),
        Binding("d,right", "move('right')", "Right", show=False, tooltip="Move right (-y)"),
        Binding("r,pageup", "move('up')", "Up", show=False, tooltip="Move up (+z)"),
        Binding("f,pagedown", "move('down')", "Down", show=False, tooltip="Move down (-z)"),
        Binding("q", "move('yaw_left')", "Yaw left", show=False, tooltip="Rotate the hand left (yaw +)"),
        Binding("e", "move('yaw_right')", "Yaw right", show=False, tooltip="Rotate the hand right (yaw -)"),
        Binding("g", "gripper", "Grip", tooltip="Open / close the gripper"),
        Binding("plus,1", "good", "Good", tooltip="Mark what the agent does as good (hold to mark a stretch)"),
        Binding("minus,2,b", "bad", "Bad", tooltip="Mark what the agent does as bad (hold to mark a stretch)"),
        Binding("p", "pause", "Pause", tooltip="Pause / resume the session"),
        Binding("m", "slow_motion", "Slow", tooltip="Slow motion on / off"),
        Binding("left_square_bracket", "speed(-1)", "Slower", show=False, tooltip="Slower"),
        Binding("right_square_bracket", "speed(1)", "Faster", show=False, tooltip="Faster (up to real time)"),
        Binding("x", "abort", "Abort", tooltip="Abort this episode (it is saved as it is)"),
        Binding("o", "open_review", "Review", show=False, tooltip="Review this session (once it has ended)"),
    ]
    HELP = (
        "The agent acts; when it goes wrong, press [b]space[/b] to take over, steer with the motion "
        "keys (hold a key: it repeats; let go and the arm stops within a quarter second), then "
        "press [b]space[/b] again to hand back. Mark what the agent does good or bad while it is in "
        "control: a mark holds while its key is held (key repeat), like a motion key. "
        "Each episode is saved the moment it ends; after each round the policy is retrained on "
        "your corrections and evaluated."
    )

    def __init__(self, options: dict, resuming: str | None = None) -> None:
        super().__init__()
        self.options = options
        self.client = None
        self.session: str | None = resuming
        self.resuming = resuming is not None
        self.hello: Hello | None = None
        self.status: Status | None = None
        self.control = "agent"
        self._expected: tuple[str, float] | None = None
        self.gripper_open = True
        self.speed_index = 0
        self.paused = False
        self.finished: Finished | None = None
        self.failure: str | None = None
        self._episode: tuple[int, int] | None = None
        self._step_status: Status | None = None
        self._step_kinds: list[str] = []
        self._stopped_reported = False
        self.running = False  # a teaching episode is in flight: only then can anyone take over
        self._refused_at = -REFUSAL_S
        self._offered: tuple | None = None  # what the footer last offered

    def compose(self) -> ComposeResult:
        yield Static("AIA Studio · starting the engine…", id="teach-title")
        with Horizontal(id="views"):
            yield CameraView("wrist (policy input)", id="wrist")
            yield CameraView("scene", id="scene")
            yield LossChart(id="teach-loss")  # in the scene's place while the policy trains
            with Vertical(id="side"):
                yield ControlBanner(id="control")
                yield RoundProgress(id="progress")
                yield Static("", id="teach-log")
        with Vertical(id="timeline-box") as box:
            box.border_title = "this episode"
            yield ControlTimeline(id="timeline")
        with Horizontal(id="bottom"):
            yield StageScoreboard(id="scoreboard")
            yield CountersPanel(id="counters")
        yield Footer()

    def on_mount(self) -> None:
        scoreboard = self.query_one("#scoreboard")
        scoreboard.border_title = "stages · now and per round"
        scoreboard.border_subtitle = STAGES_NOTE
        self.query_one(LossChart).border_title = "training loss per epoch"
        self.query_one("#counters").border_title = "feedback"
        self._show_control()
        self.set_interval(1 / POLL_HZ, self.poll)
        self.set_interval(1 / PANEL_HZ, self._paint_panels)
        self.set_interval(0.5, self._show_rates)

    def on_screen_suspend(self) -> None:
        for canvas in self.query(FrameCanvas):
            canvas.forget_graphics()

    # -- the engine -----------------------------------------------------------------------------

    def attach(self, client) -> None:
        """The engine is up: from now on the timer polls it."""
        self.client = client
        self.finished, self.failure, self._stopped_reported = None, None, False
        self.query_one("#teach-title", Static).update("AIA Studio · engine connected, waiting for the session…")

    def poll(self) -> None:
        client = self.client
        if client is None:
            return
        for message in client.drain():
            self.on_engine_message(message)
        for camera in ("wrist", "scene"):
            frame = client.latest_frame(camera)
            if frame is not None:
                rgb = np.frombuffer(frame.rgb, np.uint8).reshape(frame.height, frame.width, 3)
                self.query_one(f"#{camera}", CameraView).canvas.show(rgb)
        if not client.alive and not self._stopped_reported:
            self._stopped_reported = True
            self.app.engine_stopped(self, client)

    def on_engine_message(self, message: Message) -> None:
        handler = getattr(self, f"_on_{message.type}", None)  # the client checked its type and fields
        if handler is not None:
            handler(message)

    def _on_hello(self, m: Hello) -> None:
        self.hello = m
        self.session = m.session or self.session
        self.app.current_session = self.session
        session = one_line(str(self.session or "").rstrip("/").rsplit("/", 1)[-1])
        teacher = "you (keyboard)" if m.interactive else f"scripted {one_line(m.teacher)}"
        self.query_one("#teach-title", Static).update(
            f"[b]AIA Studio[/b] · {markup_safe(session)} · {markup_safe(one_line(m.task))} · "
            f"{markup_safe(one_line(m.method))} · teacher {markup_safe(teacher)}"
        )
        self.query_one(StageScoreboard).set_stage_names(m.stage_names)
        self.query_one(RoundProgress).configure(m.rounds, m.episodes_per_round)
        if not m.scene_camera:
            self.query_one("#scene", CameraView).canvas.clear("no scene camera in this session")
        self.speed_index = min(range(len(SPEEDS)), key=lambda i: abs(SPEEDS[i] - m.speed))
        self._show_control()
        if self.session:
            self._read_past_rounds(Path(self.session))

    @work(thread=True, exclusive=True, group="past-rounds")
    def _read_past_rounds(self, path: Path) -> None:
        """A resumed session's scoreboard starts with the rounds it already evaluated, and its
        cameras with the last frame it saved."""
        try:
            detail = read_session(path)
        except SessionReadError:
            return  # a new session has none; a damaged one is the engine's to report
        self.post_message(SessionRead(detail, {}))
        if self.resuming and detail.episodes:
            newest = detail.episodes[-1]
            try:
                playback = load_playback(newest.file)
            except Exception:  # a damaged episode is the engine's (and review's) to report
                return
            where = "demonstration" if newest.round == 0 else f"round {newest.round} episode"
            scene = playback.scene_frames[-1] if playback.scene_frames is not None else None
            self.post_message(LastFrames(playback.frames[-1], scene, f"{where} {newest.index + 1}"))

    def on_session_read(self, message: SessionRead) -> None:
        scoreboard = self.query_one(StageScoreboard)
        for r in message.detail.rounds:
            if r.round not in scoreboard.rounds:
                scoreboard.set_round(r.round, r.success_rate, r.stage_rates)

    def on_last_frames(self, message: LastFrames) -> None:
        shown = False
        for camera, rgb in (("wrist", message.wrist), ("scene", message.scene)):
            canvas = self.query_one(f"#{camera}", CameraView).canvas
            if rgb is not None and canvas.picture is None:  # live frames came first: keep them
                canvas.show(rgb)
                shown = True
        if shown:
            self._log(f"resumed: the cameras show the last saved frame ({message.label})")

    def _on_status(self, m: Status) -> None:
        self.status = m
        self.paused = m.paused
        teaching = m.phase == "teaching"
        control = (m.control or "agent") if teaching else "agent"
        expected = self._expected
        if expected and control != expected[0] and time.monotonic() < expected[1]:
            control = expected[0]  # this status is from a step before our take-over/release
        else:
            self._expected = None
        self.running = teaching and m.episode is not None
        if not self.running:
            control = "agent"
        if control == "agent" and m.gripper is not None:
            self.gripper_open = m.gripper >= 0  # take over with the agent's grip, not a default
        self.control = control
        self._show_control()
        if teaching and m.step is not None:
            self._step_status = m  # one per step: painted with the next panel refresh
        else:
            self._paint_status(m)

    def _paint_status(self, m: Status) -> None:
        self.query_one(RoundProgress).show_status(m)
        self._show_loss_chart(m.phase == "training")
        if m.counts is not None:  # statuses before the session's first phase carry none
            episode = asdict(m.episode_counts) if m.episode_counts is not None else None
            self.query_one(CountersPanel).show(asdict(m.counts), episode, m.alpha, m.interventions)
        if m.phase == "teaching" and m.stages is not None:
            self.query_one(StageScoreboard).set_episode(m.stages)

    def _paint_panels(self) -> None:
        """Per-step figures at PANEL_HZ: repainting text at the control rate would take the
        event loop's time from the camera views, and nobody reads a counter 20 times a second."""
        if self._step_status is not None:
            self._paint_status(self._step_status)
            self._step_status = None
        if self._step_kinds:
            self.query_one(ControlTimeline).extend(self._step_kinds)
            self._step_kinds = []

    def _on_step(self, m: Step) -> None:
        episode = (m.round, m.episode)
        if episode != self._episode:
            self._paint_panels()
            self._episode = episode
            self.query_one(ControlTimeline).reset(self.hello.max_steps if self.hello else 0)
            self.query_one("#timeline-box").border_title = f"round {episode[0]} · episode {episode[1] + 1}"
        self._step_kinds.append(control_kind(_label(m.source, Source), _label(m.feedback, Feedback)))

    def _on_episode_done(self, m: EpisodeDone) -> None:
        self._paint_panels()
        self.running, self.control = False, "agent"
        self._show_control()
        summary = m.summary
        outcome = "success" if summary.success else "no success"
        self._log(f"round {m.round} episode {m.episode + 1} saved: {outcome}, "
                  f"{summary.length} steps, {summary.interventions} take-overs")
        self.query_one(StageScoreboard).set_episode([bool(s) for s in summary.stages])

    def _on_train_progress(self, m: TrainProgress) -> None:
        self.query_one(RoundProgress).show_training(m)
        self.query_one(LossChart).add_train_progress(m.to_dict())
        self._show_loss_chart(True)

    def _on_eval_progress(self, m: EvalProgress) -> None:
        self.query_one(RoundProgress).show_evaluation(m)

    def _show_loss_chart(self, training: bool) -> None:
        """While the policy trains no camera moves: the scene view gives its place to the loss
        curve, every round's so far (pre-training is round 0)."""
        chart = self.query_one(LossChart)
        if chart.display != training:
            chart.display = training
            self.query_one("#scene", CameraView).display = not training

    def _on_round_done(self, m: RoundDone) -> None:
        record = m.record
        self.query_one(StageScoreboard).set_round(m.round, record.success_rate, record.stage_rates)
        self._log(f"round {m.round} evaluated: success {percent(record.success_rate)}")

    def _on_log(self, m: Log) -> None:
        text = plain(m.text)
        if m.level in ("warning", "error"):
            self.notify(text, severity="warning", markup=False)
        self._log(text)

    def _on_error(self, m: Error) -> None:
        self.failure = plain(m.message or "unknown error")
        self.notify(self.failure, title="engine error", severity="error", markup=False)
        self._log(f"error: {self.failure}")

    def _on_finished(self, m: Finished) -> None:
        self.finished = m
        self.session = m.session or self.session
        self.app.current_session = None if m.complete else self.session
        text = "session finished" if m.complete else f"session stopped ({plain(m.reason)})"
        self._log(f"{text} · o: review it · ctrl+q: quit")
        self.notify(f"{text}. Press o to review it.", markup=False)
        self.running = False
        self._show_control()

    def _log(self, text: str) -> None:
        self.query_one("#teach-log", Static).update(markup_safe(text), layout=False)

    # -- display ------------------------------------------------------------------------------

    @property
    def interactive(self) -> bool:
        if self.hello is not None:
            return self.hello.interactive
        return self.options.get("teacher", KEYBOARD) == KEYBOARD

    def _show_control(self) -> None:
        phase = self.status.phase if self.status is not None else "starting"
        finished = self.finished is not None
        self.query_one(ControlBanner).show(self.control, self.interactive, self.paused, SPEEDS[self.speed_index],
                                           self.gripper_open, phase, self.running, finished)
        offered = (self.control, self.running, self.interactive, finished)
        if offered != self._offered:  # the footer offers what the keys do now
            self._offered = offered
            self.refresh_bindings()

    def _show_rates(self) -> None:
        views = list(self.query(CameraView))
        parts = [f"{v.id} {v.canvas.frames_per_second:.0f} fps" for v in views if v.canvas.frames_per_second]
        latencies = getattr(self.client, "move_latencies", None)
        if latencies:
            parts.append(f"key→motion {1000 * statistics.median(latencies[-50:]):.0f} ms")
        parts.append(self.app.graphics_name())
        box = self.query_one("#timeline-box")
        if box.border_subtitle != " · ".join(parts):
            box.border_subtitle = " · ".join(parts)

    # -- keys -----------------------------------------------------------------------------------

    def check_action(self, action: str, parameters: tuple) -> bool | None:
        """What the footer offers follows the moment: take over only while the agent runs an
        episode, hand back and the gripper only in the operator's control, nothing of an
        episode's keys when none runs or a scripted teacher teaches."""
        if action == "open_review":
            return self.finished is not None
        if action in ("take_over", "hand_back", "move", "gripper", "good", "bad", "abort"):
            if not (self.interactive and self.running and self.finished is None):
                return False
            if action == "take_over":
                return self.control == "agent"
            if action in ("hand_back", "move", "gripper"):
                return self.control == "operator"
        return True

    def _send(self, command: str, *args) -> bool:
        if self.client is None or not self.client.alive or self.finished is not None:
            return False
        try:
            getattr(self.client, command)(*args)
        except Exception as exc:  # the client raises its own error once the engine is gone
            self.notify(plain(f"could not send {command}: {exc}"), severity="error", markup=False)
            return False
        return True

    def _teaching(self) -> bool:
        return self.running and self.interactive

    def action_take_over(self) -> None:
        if self._teaching() and self.control == "agent" and self._send("take_over"):
            self.control, self._expected = "operator", ("operator", time.monotonic() + EXPECT_S)
            self._show_control()

    def action_hand_back(self) -> None:
        if self._teaching() and self.control == "operator" and self._send("release"):
            self.control, self._expected = "agent", ("agent", time.monotonic() + EXPECT_S)
            self._show_control()

    def action_move(self, motion: str) -> None:
        if self.control != "operator" or not self._teaching():
            return  # never move the arm unless the operator holds control
        direction, yaw = MOTIONS[motion]
        self._send("move", tuple(self.hello.move_step_m * d for d in direction), self.hello.yaw_step_rad * yaw,
                   1.0 if self.gripper_open else -1.0)

    def action_gripper(self) -> None:
        if self.control != "operator" or not self._teaching():
            return  # the footer offers the key only then; a press racing a hand-back does nothing
        self.gripper_open = not self.gripper_open
        self._send("move", (0.0, 0.0, 0.0), 0.0, 1.0 if self.gripper_open else -1.0)
        self._show_control()

    def _mark(self, mark: str) -> None:
        """Each press and key repeat refreshes the engine's latch; the timeline shows the steps
        it marked. In the operator's control nothing is sent: those steps are corrections."""
        if not self._teaching():
            return
        if self.control == "operator":
            now = time.monotonic()
            if now - self._refused_at >= REFUSAL_S:
                self._refused_at = now
                self._log(f"{mark} mark not sent: marks label the agent's own steps, and you are in "
                          "control; hand back (space) to mark what the agent does")
            return
        self._send(mark)

    def action_good(self) -> None:
        self._mark("good")

    def action_bad(self) -> None:
        self._mark("bad")

    def action_pause(self) -> None:
        if self._send("pause", not self.paused):
            self.paused = not self.paused
            self._show_control()

    def _set_speed(self, index: int) -> None:
        index = min(max(index, 0), len(SPEEDS) - 1)
        if index != self.speed_index and self._send("speed", SPEEDS[index]):
            self.speed_index = index
            self._show_control()

    def action_speed(self, step: int) -> None:
        self._set_speed(self.speed_index - step)  # SPEEDS run from fast to slow

    def action_slow_motion(self) -> None:
        self._set_speed(SLOW_MOTION if self.speed_index == 0 else 0)

    def action_abort(self) -> None:
        if self._teaching() and self._send("abort"):
            self._log("episode aborted: it is saved as it is")

    def action_open_review(self) -> None:
        self.app.open_review(self.session)


def _label(name: str, enum) -> int:
    """A source/feedback label, sent by its lower-case name."""
    return int(enum[name.upper()])

