"""Who is in control right now, and what the operator can do about it: while an episode runs,
the agent or the operator; between episodes, what the session is doing instead."""

from __future__ import annotations

from textual.widgets import Static

BETWEEN_EPISODES = {  # each fits the side panel's 30 columns on one line
    "starting": "the engine is starting",
    "demos": "the oracle demonstrates",
    "training": "the policy trains",
    "evaluating": "the new policy is evaluated",
    "teaching": "the next episode starts soon",
}


class ControlBanner(Static):
    """"AGENT in control" with the take-over hint, or "YOU are in control" with the motion keys;
    "NO EPISODE running" with the reason when nobody can take over.

    The ``-operator`` class lets the theme make the operator state unmistakable.
    """

    _shown = ""

    def show(self, control: str, interactive: bool, paused: bool, speed: float, gripper_open: bool,
             phase: str = "teaching", running: bool = True, finished: bool = False) -> None:
        operator = running and control == "operator"
        self.set_class(operator, "-operator")
        self.set_class(paused, "-paused")
        if finished:
            lines = ["[b]SESSION ENDED[/b]", "o review · ctrl+q quit"]
        elif not running:
            lines = ["[b]NO EPISODE[/b] running", BETWEEN_EPISODES.get(phase, phase)]
        elif not interactive:
            lines = ["[b]YOU[/b] (scripted) in control" if operator else "[b]AGENT[/b] in control",
                     "scripted teacher: watch", "p pause · m slow motion"]
        elif operator:
            lines = ["[b]YOU[/b] are in control", "[b]space[/b] hand back", "w/s a/d move · r/f up/down",
                     f"q/e yaw · g gripper: {'open' if gripper_open else 'closed'}"]
        else:
            lines = ["[b]AGENT[/b] in control", "[b]space[/b] take over", "hold +/1 good · -/2/b bad"]
        if paused and not finished:
            lines.append("[b]PAUSED[/b] · p resumes")
        elif speed < 1 and not finished:
            lines.append(f"slow motion ×{speed:g} · m")
        text = "\n".join(lines)
        if text != self._shown:
            self.update(text, layout=text.count("\n") != self._shown.count("\n"))
            self._shown = text
