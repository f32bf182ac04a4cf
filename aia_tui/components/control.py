"""Who is in control right now, and what the operator can do about it."""

from __future__ import annotations

from textual.widgets import Static


class ControlBanner(Static):
    """"AGENT in control" with the take-over hint, or "YOU are in control" with the motion keys.

    The ``-operator`` class lets the theme make the operator state unmistakable.
    """

    _shown = ""

    def show(self, control: str, interactive: bool, paused: bool, speed: float, gripper_open: bool) -> None:
        operator = control == "operator"
        self.set_class(operator, "-operator")
        self.set_class(paused, "-paused")
        if not interactive:
            lines = ["[b]YOU[/b] (scripted) in control" if operator else "[b]AGENT[/b] in control",
                     "scripted teacher: watch", "p pause · m slow motion"]
        elif operator:
            lines = ["[b]YOU[/b] are in control", "[b]space[/b] release", "w/s a/d move · r/f up/down",
                     f"q/e yaw · g gripper: {'open' if gripper_open else 'closed'}"]
        else:
            lines = ["[b]AGENT[/b] in control", "[b]space[/b] take over", "+/1 good · -/2/b bad"]
        if paused:
            lines.append("[b]PAUSED[/b] · p resumes")
        elif speed < 1:
            lines.append(f"slow motion ×{speed:g} · m")
        text = "\n".join(lines)
        if text != self._shown:
            self.update(text, layout=text.count("\n") != self._shown.count("\n"))
            self._shown = text
