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
from pathlib import Path

import numpy as np
from textual import work
from textual.app import ComposeResult
from textual.binding import Binding
from textual.containers import Horizontal, Vertical
from textual.screen import Screen
from textual.widgets import Footer, Static

from aia_engine.data.labels import Feedback, Source
from aia_engine.teach.keyboard import KEY_STEP_M, KEY_YAW_STEP_RAD
from aia_tui.components.camera import CameraView, FrameCanvas
from aia_tui.components.control import ControlBanner
from aia_tui.components.counters import CountersPanel
from aia_tui.components.progress import RoundProgress
from aia_tui.components.scoreboard import StageScoreboard, percent
from aia_tui.components.timeline import ControlTimeline
from aia_tui.messages import SessionRead
from aia_tui.safe_text import markup_safe, plain
from aia_tui.sessions import SessionReadError, control_kind, read_session

POLL_HZ = 30
PANEL_HZ = 8
MOVE_STEP_M = KEY_STEP_M  # per control step while the key repeats (CEILing's rate)
YAW_STEP_RAD = KEY_YAW_STEP_RAD
EXPECT_S = 0.3  # how long a sent take-over/release outranks statuses of steps before it
SPEEDS = (1.0, 0.5, 0.25, 0.1)
SLOW_MOTION = 2  # m toggles between real time and SPEEDS[SLOW_MOTION]
MOTIONS = {
    "forward": ((1, 0, 0), 0), "back": ((-1, 0, 0), 0),
    "left": ((0, 1, 0), 0), "right": ((0, -1, 0), 0),
    "up": ((0, 0, 1), 0), "down": ((0, 0, -1), 0),
    "yaw_left": ((0, 0, 0), 1), "yaw_right": ((0, 0, 0), -1),
}


def _label(value, enum) -> int:
    """A source/feedback label sent as an int or as its lower-case name."""
    return int(enum[value.upper()]) if isinstance(value, str) else int(value)


class TeachScreen(Screen):
    BINDINGS = [
        Binding("space", "toggle_control", "Take over", tooltip="Take over from the agent / hand control back"),
        Binding("w,up", "move('forward')", "Forward", show=False, tooltip="Move forward (+x)"),
        Binding("s,down", "move('back')", "Back", show=False, tooltip="Move back (-x)"),
        Binding("a,left", "move('left')", "Left", show=False, tooltip="Move left (+y)"),
        Binding("d,right", "move('right')", "Right", show=False, tooltip="Move right (-y)"),
        Binding("r,pageup", "move('up')", "Up", show=False, tooltip="Move up (+z)"),
        Binding("f,pagedown", "move('down')", "Down", show=False, tooltip="Move down (-z)"),
        Binding("q", "move('yaw_left')", "Yaw left", show=False, tooltip="Rotate the hand left (yaw +)"),
        Binding("e", "move('yaw_right')", "Yaw right", show=False, tooltip="Rotate the hand right (yaw -)"),
        Binding("g", "gripper", "Grip", tooltip="Open / close the gripper"),
        Binding("plus,1", "good", "Good", tooltip="Mark what the agent does as good"),
        Binding("minus,2,b", "bad", "Bad", tooltip="Mark what the agent does as bad"),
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
        "press [b]space[/b] again to hand back. Mark what the agent does good or bad at any time. "
        "Each episode is saved the moment it ends; after each round the policy is retrained on "
        "your corrections and evaluated."
    )

    def __init__(self, options: dict, resuming: str | None = None) -> None:
        super().__init__()
        self.options = options
        self.client = None
        self.session: str | None = resuming
        self.hello: dict = {}
        self.status: dict = {}
        self.control = "agent"
        self._expected: tuple[str, float] | None = None
        self.gripper_open = True
        self.speed_index = 0
        self.paused = False
        self.finished: dict | None = None
        self.failure: str | None = None
        self._episode: tuple[int, int] | None = None
        self._step_status: dict | None = None
        self._step_kinds: list[str] = []
        self._stopped_reported = False

    def compose(self) -> ComposeResult:
        yield Static("AIA Studio · starting the engine…", id="teach-title")
        with Horizontal(id="views"):
            yield CameraView("wrist (policy input)", id="wrist")
            yield CameraView("scene", id="scene")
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
        self.query_one("#scoreboard").border_title = "stages · now and per round"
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
            handler = getattr(self, f"_on_{message.get('type')}", None)
            if handler is not None:
                handler(message)
        for camera in ("wrist", "scene"):
            frame = client.latest_frame(camera)
            if frame is not None:
                rgb = np.frombuffer(frame.rgb, np.uint8).reshape(frame.height, frame.width, 3)
                self.query_one(f"#{camera}", CameraView).canvas.show(rgb)
        if not client.alive and not self._stopped_reported:
            self._stopped_reported = True
            self.app.engine_stopped(self, client)

    def _on_hello(self, m: dict) -> None:
        self.hello = m
        self.session = m.get("session", self.session)
        session = plain(str(self.session or "").rstrip("/").rsplit("/", 1)[-1])
        teacher = "you (keyboard)" if m.get("interactive") else f"scripted {plain(m.get('teacher', '?'))}"
        self.query_one("#teach-title", Static).update(
            f"[b]AIA Studio[/b] · {markup_safe(session)} · {markup_safe(m.get('task', '?'))} · "
            f"{markup_safe(m.get('method', '?'))} · teacher {markup_safe(teacher)}"
        )
        self.query_one(StageScoreboard).set_stage_names(m.get("stage_names", ()))
        self.query_one(RoundProgress).configure(int(m.get("rounds", 0)), int(m.get("episodes_per_round", 0)))
        if not m.get("scene_camera", True):
            self.query_one("#scene", CameraView).canvas.clear("no scene camera in this session")
        speed = float(m.get("speed", 1.0))
        self.speed_index = min(range(len(SPEEDS)), key=lambda i: abs(SPEEDS[i] - speed))
        self._show_control()
        if self.session:
            self._read_past_rounds(Path(self.session))

    @work(thread=True, exclusive=True, group="past-rounds")
    def _read_past_rounds(self, path: Path) -> None:
        """A resumed session's scoreboard starts with the rounds it already evaluated."""
        try:
            self.post_message(SessionRead(read_session(path), {}))
        except SessionReadError:
            pass  # a new session has none; a damaged one is the engine's to report

    def on_session_read(self, message: SessionRead) -> None:
        scoreboard = self.query_one(StageScoreboard)
        for r in message.detail.rounds:
            if r.round not in scoreboard.rounds:
                scoreboard.set_round(r.round, r.success_rate, r.stage_rates)

    def _on_status(self, m: dict) -> None:
        self.status = m
        self.paused = bool(m.get("paused", self.paused))
        control = m.get("control", "agent") if m.get("phase") == "teaching" else "agent"
        expected = self._expected
        if expected and control != expected[0] and time.monotonic() < expected[1]:
            control = expected[0]  # this status is from a step before our take-over/release
        else:
            self._expected = None
        if control == "agent" and isinstance(m.get("gripper"), (int, float)):
            self.gripper_open = m["gripper"] >= 0  # take over with the agent's grip, not a default
        self.control = control
        self._show_control()
        if m.get("phase") == "teaching" and "step" in m:
            self._step_status = m  # one per step: painted with the next panel refresh
        else:
            self._paint_status(m)

    def _paint_status(self, m: dict) -> None:
        self.query_one(RoundProgress).show_status(m)
        if "counts" in m:  # statuses between episodes carry none: keep the last figures
            self.query_one(CountersPanel).show(m["counts"], m.get("episode_counts"), m.get("alpha"),
                                               m.get("interventions"))
        if m.get("phase") == "teaching" and "stages" in m:
            self.query_one(StageScoreboard).set_episode(m["stages"])

    def _paint_panels(self) -> None:
        """Per-step figures at PANEL_HZ: repainting text at the control rate would take the
        event loop's time from the camera views, and nobody reads a counter 20 times a second."""
        if self._step_status is not None:
            self._paint_status(self._step_status)
            self._step_status = None
        if self._step_kinds:
            self.query_one(ControlTimeline).extend(self._step_kinds)
            self._step_kinds = []

    def _on_step(self, m: dict) -> None:
        episode = (m.get("round", 0), m.get("episode", 0))
        if episode != self._episode:
            self._paint_panels()
            self._episode = episode
            self.query_one(ControlTimeline).reset(int(self.hello.get("max_steps", 0)))
            self.query_one("#timeline-box").border_title = f"round {episode[0]} · episode {episode[1] + 1}"
        self._step_kinds.append(control_kind(_label(m.get("source", 1), Source), _label(m.get("feedback", 0), Feedback)))

    def _on_episode_done(self, m: dict) -> None:
        self._paint_panels()
        summary = m.get("summary", {})
        outcome = "success" if summary.get("success") else "no success"
        self._log(f"round {m.get('round')} episode {int(m.get('episode', 0)) + 1} saved: {outcome}, "
                  f"{summary.get('length', '?')} steps, {summary.get('interventions', 0)} take-overs")
        if "stages" in summary:
            self.query_one(StageScoreboard).set_episode([bool(s) for s in summary["stages"]])

    def _on_train_progress(self, m: dict) -> None:
        self.query_one(RoundProgress).show_training(m)

    def _on_eval_progress(self, m: dict) -> None:
        self.query_one(RoundProgress).show_evaluation(m)

    def _on_round_done(self, m: dict) -> None:
        record = m.get("record", {})
        self.query_one(StageScoreboard).set_round(m.get("round", 0), record.get("success_rate"),
                                                  record.get("stage_rates", ()))
        self._log(f"round {m.get('round')} evaluated: success {percent(record.get('success_rate'))}")

    def _on_log(self, m: dict) -> None:
        text = plain(m.get("text", ""))
        if m.get("level") in ("warning", "error"):
            self.notify(text, severity="warning", markup=False)
        self._log(text)

    def _on_error(self, m: dict) -> None:
        self.failure = plain(m.get("message") or m.get("text") or "unknown error")
        self.notify(self.failure, title="engine error", severity="error", markup=False)
        self._log(f"error: {self.failure}")

    def _on_finished(self, m: dict) -> None:
        self.finished = m
        self.session = m.get("session", self.session)
        complete = m.get("complete", True)
        text = "session finished" if complete else f"session stopped ({plain(m.get('reason', ''))})"
        self._log(f"{text} · o: review it · ctrl+q: quit")
        self.notify(f"{text}. Press o to review it.", markup=False)
        self.refresh_bindings()

    def _log(self, text: str) -> None:
        self.query_one("#teach-log", Static).update(markup_safe(text), layout=False)

    # -- display ------------------------------------------------------------------------------

    @property
    def interactive(self) -> bool:
        return bool(self.hello.get("interactive", self.options.get("teacher", "keyboard") == "keyboard"))

    def _show_control(self) -> None:
        self.query_one(ControlBanner).show(self.control, self.interactive, self.paused, SPEEDS[self.speed_index],
                                           self.gripper_open)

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
        if action == "open_review":
            return self.finished is not None
        if action in ("toggle_control", "move", "gripper", "good", "bad", "abort"):
            return self.interactive or None  # shown dimmed for a scripted teacher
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
        return self.status.get("phase") == "teaching" and self.interactive

    def action_toggle_control(self) -> None:
        if not self._teaching():
            self.notify("Take-overs work during teaching episodes.", severity="warning")
            return
        if self.control == "operator":
            if self._send("release"):
                self.control, self._expected = "agent", ("agent", time.monotonic() + EXPECT_S)
        elif self._send("take_over"):
            self.control, self._expected = "operator", ("operator", time.monotonic() + EXPECT_S)
        self._show_control()

    def action_move(self, motion: str) -> None:
        if self.control != "operator" or not self._teaching():
            return  # never move the arm unless the operator holds control
        direction, yaw = MOTIONS[motion]
        self._send("move", tuple(MOVE_STEP_M * d for d in direction), YAW_STEP_RAD * yaw,
                   1.0 if self.gripper_open else -1.0)

    def action_gripper(self) -> None:
        if self.control != "operator" or not self._teaching():
            self.notify("Take over (space) to use the gripper.", severity="warning")
            return
        self.gripper_open = not self.gripper_open
        self._send("move", (0.0, 0.0, 0.0), 0.0, 1.0 if self.gripper_open else -1.0)
        self._show_control()

    def action_good(self) -> None:
        if self._teaching() and self._send("good"):
            self._log("marked good")

    def action_bad(self) -> None:
        if self._teaching() and self._send("bad"):
            self._log("marked bad")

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
