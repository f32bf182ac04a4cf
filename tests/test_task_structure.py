"""How tasks are put together: the registry is data with no import circle, a task is one
module and one registry entry, every picking task shares one grasp approach, and every body
in a scene is built by the world's named builders."""

import ast
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

import aia_engine.tasks
from aia_engine.sim.panda import CONTROL_DT
from aia_engine.sim.world import World
from aia_engine.tasks import registry
from aia_engine.tasks.base import (
    GRASP_HOVER,
    MAX_ACCEL,
    MISSED_GRASP,
    SETTLE_SPEED,
    Command,
    Task,
)
from aia_engine.tasks.env import TaskEnv
from aia_engine.tasks.registry import UnknownTaskError, task_class, task_names
from aia_engine.teach.demos import record_oracle_episode

TASKS_DIR = Path(aia_engine.tasks.__file__).parent


def _imports(path: Path) -> set[str]:
    """The aia_engine.tasks modules that ``path`` imports, anywhere in it."""
    found = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom) and node.module:
            if node.module == "aia_engine.tasks":
                found.update(f"aia_engine.tasks.{alias.name}" for alias in node.names)
            else:
                found.add(node.module)
        elif isinstance(node, ast.Import):
            found.update(alias.name for alias in node.names)
    return {name for name in found if name.startswith("aia_engine.tasks.")}


def test_the_tasks_package_has_no_import_circle():
    graph = {f"aia_engine.tasks.{path.stem}": _imports(path) for path in TASKS_DIR.glob("*.py")}
    graph.pop("aia_engine.tasks.__init__")
    done, on_path = set(), []

    def visit(module):
        if module in on_path:
            pytest.fail("import circle: " + " -> ".join([*on_path[on_path.index(module):], module]))
        if module in done:
            return
        on_path.append(module)
        for imported in graph.get(module, ()):
            visit(imported)
        on_path.pop()
        done.add(module)

    for module in graph:
        visit(module)
    task_modules = {where.partition(":")[0] for where in registry.TASKS.values()}
    assert graph["aia_engine.tasks.registry"].isdisjoint(task_modules)
    assert all("aia_engine.tasks.registry" not in graph[module] for module in task_modules)


def test_listing_the_tasks_imports_no_task_and_no_pybullet():
    probe = textwrap.dedent("""
        import sys
        from aia_engine.tasks.registry import task_names
        print(len(task_names()))
        loaded = [m for m in sys.modules if m.startswith("aia_engine.tasks.") or m == "pybullet"]
        print(sorted(loaded))
    """)
    out = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, check=True)
    assert out.stdout.split("\n")[:2] == ["6", "['aia_engine.tasks.registry']"]


def test_every_entry_names_its_class_and_the_class_its_name():
    for name in task_names():
        cls = task_class(name)
        assert issubclass(cls, Task) and cls.name == name
        assert registry.TASKS[name] == f"{cls.__module__}:{cls.__qualname__}"


def test_an_entry_whose_class_has_another_name_is_refused(monkeypatch):
    monkeypatch.setitem(registry.TASKS, "lift", "aia_engine.tasks.pick_and_lift:PickAndLift")
    with pytest.raises(RuntimeError, match="the class is named 'pick_and_lift'"):
        task_class("lift")


REACH_TASK = '''
"""Touch a cube: the smallest task, one module and one registry entry."""

import numpy as np

from aia_engine.tasks.base import CORRECT_TRAJECTORY, Command, Task


class TouchCube(Task):
    name = "touch_cube"
    description = "move the hand down onto the cube"
    stage_names = (CORRECT_TRAJECTORY, "above cube", "touch")

    def build(self, rng):
        self.cube = self.world.add_box("cube", [0.02] * 3, [0.5, rng.uniform(-0.1, 0.1), 0.02])

    def _top(self):
        return self.world.position(self.cube) + [0, 0, 0.05]

    def success(self):
        return bool(np.linalg.norm(self.robot.ee_position() - self._top()) < 0.01)

    def stage_checks(self):
        return [bool(np.linalg.norm(self.robot.ee_position()[:2] - self._top()[:2]) < 0.02)]

    def first_subgoal(self):
        return self._top()

    def oracle(self) -> Command:
        return self.move_to(self._top(), 1.0)

    def target_bodies(self):
        return [self.cube]
'''


def test_a_task_module_registered_by_one_entry_is_found_and_runs(tmp_path, monkeypatch):
    (tmp_path / "touch_cube_task.py").write_text(REACH_TASK)
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.setitem(registry.TASKS, "touch_cube", "touch_cube_task:TouchCube")

    assert task_names()[-1] == "touch_cube"
    assert task_class("touch_cube").__module__ == "touch_cube_task"
    assert "touch_cube" in str(UnknownTaskError("nope"))
    env = TaskEnv("touch_cube", wrist_camera=False)
    try:
        episode = record_oracle_episode(env, 0)
        assert episode.success and episode.stages_reached.all()
        assert env.world.bodies == {"table": 0, "panda": 1, "cube": 2}
    finally:
        env.close()


class _Robot:
    """A hand at ``ee`` moving at ``velocity``, the fingers ``opening`` apart."""

    def __init__(self, ee, velocity=(0.0, 0.0, 0.0), opening=0.08):
        self.ee, self.velocity = np.asarray(ee, float), np.asarray(velocity, float)
        self.opening = opening

    def ee_position(self):
        return self.ee

    def ee_velocity(self):
        return self.velocity

    def ee_yaw_rate(self):
        return 0.0

    def gripper_opening(self):
        return self.opening


def _grasp(ee, velocity=(0.0, 0.0, 0.0), opening=0.08, dyaw=0.0) -> Command:
    task = task_class("pick_and_lift")()
    task.robot = _Robot(ee, velocity, opening)
    return task.grasp_from_above(np.array([0.6, 0.0, 0.02]), 0.04, dyaw)


def _first_step_toward(ee, goal):
    """From rest, ``move_to`` steps toward ``goal`` by exactly MAX_ACCEL * dt^2."""
    heading = np.subtract(goal, ee) / np.linalg.norm(np.subtract(goal, ee))
    return heading * MAX_ACCEL * CONTROL_DT**2


def test_grasp_from_above_goes_to_the_hover_point_first():
    command = _grasp([0.5, 0.0, 0.30], dyaw=0.3)
    hover = [0.6, 0.0, 0.02 + GRASP_HOVER]
    np.testing.assert_allclose(command.dpos, _first_step_toward([0.5, 0.0, 0.30], hover))
    assert command.gripper == 1.0 and command.dyaw > 0.0


def test_grasp_from_above_descends_only_when_centred_turned_and_settled():
    centred = [0.6, 0.0, 0.08]
    # Centred, but still turning: it stays at its height (clipped to the hover band).
    assert np.allclose(_grasp(centred, dyaw=0.1).dpos, 0.0)
    # Centred, turned and at rest: straight down onto the grasp point.
    np.testing.assert_allclose(_grasp(centred).dpos, _first_step_toward(centred, [0.6, 0.0, 0.02]))
    # Still sliding sideways: not settled, so no descent yet.
    assert np.allclose(_grasp(centred, velocity=(3 * SETTLE_SPEED, 0.0, 0.0)).dpos, 0.0)


def test_grasp_from_above_closes_at_the_point_and_retries_a_missed_grasp():
    closing = _grasp([0.6, 0.0, 0.022])
    assert (closing.dpos.tolist(), closing.dyaw, closing.gripper) == ([0.0, 0.0, 0.0], 0.0, -1.0)
    missed = _grasp([0.6, 0.0, 0.022], opening=0.04 - MISSED_GRASP - 0.001)
    assert missed.gripper == 1.0
    back_up = [0.6, 0.0, 0.02 + GRASP_HOVER]
    np.testing.assert_allclose(missed.dpos, _first_step_toward([0.6, 0.0, 0.022], back_up))


def test_grasp_approach_is_written_once():
    """The four picking tasks call the base's approach; none carries its own copy."""
    for name in ("pick_and_lift", "take_lid_off_saucepan", "unplug_charger", "put_rubbish_in_bin"):
        source = Path(sys.modules[task_class(name).__module__].__file__).read_text()
        assert source.count("self.grasp_from_above(") == 1, name
        assert "gripper_opening() <" not in source, f"{name} checks for a missed grasp itself"


def test_no_task_calls_pybullet_itself():
    for name in task_names():
        source = Path(sys.modules[task_class(name).__module__].__file__).read_text()
        assert ".bullet" not in source and "pybullet" not in source, name


@pytest.mark.parametrize(
    "name, bodies",
    [
        ("pick_and_lift", ["block", "distractor_1", "distractor_2"]),
        ("push_button", ["button"]),
        ("close_microwave", ["microwave"]),
        ("take_lid_off_saucepan", ["pan", "lid"]),
        ("unplug_charger", ["wall", "charger"]),
        ("put_rubbish_in_bin", ["rubbish", "tomato_1", "tomato_2", "bin"]),
    ],
)
def test_every_body_in_a_scene_is_named_in_the_order_it_was_built(name, bodies):
    env = TaskEnv(name, wrist_camera=False)
    try:
        env.reset(0)
        world = env.world
        names = ["table", "panda", *bodies]
        assert world.bodies == {body: i for i, body in enumerate(names)}
        assert world.bullet.getNumBodies() == len(names)
        assert set(env.task.target_bodies()) <= set(world.bodies.values())
        env.reset(1)  # a new scene names its bodies afresh
        assert list(world.bodies) == names
    finally:
        env.close()


def test_a_name_is_given_once_and_a_missing_name_is_told():
    world = World()
    try:
        world.add_box("crate", [0.02] * 3, [0.5, 0.0, 0.02])
        with pytest.raises(ValueError, match="'crate' is already in this scene"):
            world.add_cylinder("crate", 0.02, 0.04, [0.5, 0.1, 0.02])
        assert world.body("crate") == 1
        with pytest.raises(KeyError, match="no body named 'lid'; this scene has table, crate"):
            world.body("lid")
    finally:
        world.close()
