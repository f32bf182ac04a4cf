"""Who is in control right now, and what the operator can do about it."""

from __future__ import annotations

from textual.widgets import Static


class ControlBanner(Static):
    """"AGENT in control" with the take-over hint, or "YOU are in control" with the motion keys.

    The ``-operator`` class lets the theme make the operator state unmistakable.
    """

    def show(self, control: str, interactive: bool, paused: bool, speed: float, gripper_open: bool) -> None:
        operator = control == "operator"
        self.set_class(operator, "-operator")
        self.set_class(paused, "-paused")
        if not interactive:
            who = "YOU (scripted teacher)" if operator else "AGENT"
            lines = [f"[b]{who}[/b] in control", "scripted teacher: watch, pause, slow down"]
        elif operator:
            grip = "open" if gripper_open else "closed"
            lines = [
                "[b]YOU[/b] are in control · [b]space[/b] release",
                f"w/s a/d r/f move · q/e yaw · g gripper ({grip})",
            ]
        else:
            lines = ["[b]AGENT[/b] in control · [b]space[/b] take over", "+/1 good · -/2/b bad"]
        state = "[b]PAUSED[/b] (p)" if paused else ("" if speed >= 1 else f"slow motion ×{speed:g}")
        if state:
            lines.append(state)
        self.update("\n".join(lines))
