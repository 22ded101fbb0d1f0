"""`raps.suites.info`: a task's static facts from class-level data, without building a simulation, and
the same facts as the built env has them."""

import mujoco
import pytest

import raps
from raps.arms.osc import OscArm
from raps.suites import TaskInfo, info

TASKS = raps.list_tasks()
#: Default horizons per control, per suite (README's task table): primitives, raw control periods,
#: DMP decisions of 5 periods each, SPiRL skills of 10, PARROT latents of one.
HORIZONS = {
    "metaworld": {"primitives": 5, "raw": 500, "vices": 500, "dmp": 100, "spirl": 50, "parrot": 500},
    "kitchen": {
        "primitives": 5,
        "raw": 280,
        "joint_velocity": 280,
        "vices": 280,
        "dmp": 56,
        "spirl": 28,
        "parrot": 280,
    },
    "robosuite": {"primitives": 5, "raw": 500, "vices": 500, "dmp": 100, "spirl": 50, "parrot": 500},
}


@pytest.fixture
def no_simulation(monkeypatch):
    """Every way a MuJoCo model or its data gets built raises."""

    def built(*args, **kwargs):
        raise AssertionError("a MuJoCo model was built")

    for name in ("from_xml_string", "from_xml_path", "from_binary_path"):
        monkeypatch.setattr(mujoco.MjModel, name, staticmethod(built))
    monkeypatch.setattr(mujoco.MjSpec, "compile", built)
    monkeypatch.setattr(mujoco, "MjData", built)


def test_info_builds_no_simulation(no_simulation):
    with pytest.raises(AssertionError, match="model was built"):
        raps.make("metaworld-reach", obs="state")  # the patch works
    for task in TASKS:
        assert isinstance(info(task), TaskInfo)


def test_make_checks_controls_and_robots_before_building(no_simulation):
    with pytest.raises(ValueError, match="control='joint_velocity' is offered by kitchen tasks only"):
        raps.make("metaworld-reach", control="joint_velocity", obs="state")
    with pytest.raises(ValueError, match="robot= applies to robosuite tasks only"):
        raps.make("kitchen-microwave", robot="Panda", obs="state")
    with pytest.raises(ValueError, match="unknown robot 'XArm6'.*allowed robots.*XArm7"):
        raps.make("robosuite-lift", robot="XArm6", obs="state")
    with pytest.raises(ValueError, match="control='dmpp' is not allowed.*joint_velocity"):
        raps.make("robosuite-lift", control="dmpp", obs="state")


def test_every_task_has_its_suites_facts():
    for task in TASKS:
        suite = task.split("-", 1)[0]
        facts = info(task)
        expected = dict(HORIZONS[suite])
        if task.startswith("kitchen-multitask"):
            expected["primitives"] = 15
            assert len(facts.subtasks) == 4
        else:
            assert facts.subtasks == ()
        assert facts.horizons == expected and facts.controls == tuple(expected), task
        assert facts.horizon("raw") == expected["raw"]
        assert (facts.robots != ()) == (suite == "robosuite") and facts.turns_hand == (suite != "robosuite")
        assert set(facts.primitive_set) <= set(facts.primitives)
    goal_tasks = [t for t in TASKS if info(t).goal_condition is not None]
    assert goal_tasks == ["metaworld-hand-insert", "metaworld-sweep-into"]
    assert [t for t in TASKS if "progress" in info(t).rewards] == goal_tasks
    assert [t for t in TASKS if "dense" not in info(t).rewards] == [t for t in TASKS if "kitchen" in t]
    assert len(info("metaworld-drawer-close").primitive_set) == 10
    assert len(info("kitchen-kettle").primitive_set) == 12 and len(info("robosuite-door").primitive_set) == 10
    assert info("robosuite-lift").robots[0] == "Panda"


def test_horizon_of_a_control_the_task_lacks():
    with pytest.raises(ValueError, match="control='joint_velocity' is not offered by metaworld-reach"):
        info("metaworld-reach").horizon("joint_velocity")
    with pytest.raises(ValueError, match="unknown task 'metaworld-nope'"):
        info("metaworld-nope")


#: Controls that need a trained prior (prior=PATH): their built horizons are tested in tests/test_parrot.py.
PRIOR_CONTROLS = ("spirl", "parrot")
#: One task per suite and control (plus a multi-task, a goal-conditioned task and Door's own budgets).
BUILT = [
    *[("metaworld-drawer-close", c) for c in HORIZONS["metaworld"] if c not in PRIOR_CONTROLS],
    ("metaworld-sweep-into", "primitives"),
    *[("kitchen-microwave", c) for c in HORIZONS["kitchen"] if c not in PRIOR_CONTROLS],
    ("kitchen-multitask-1", "primitives"),
    ("kitchen-multitask-2", "dmp"),
    *[("robosuite-lift", c) for c in HORIZONS["robosuite"] if c not in PRIOR_CONTROLS],
    ("robosuite-door", "primitives"),
]


@pytest.mark.parametrize("task_id,control", BUILT)
def test_info_matches_the_built_env(task_id, control):
    facts = info(task_id)
    env = raps.make(task_id, control=control, obs="state")
    u = env.unwrapped
    task = u.task
    assert u.horizon == facts.horizon(control)
    assert task.controls == facts.controls and task.rewards == facts.rewards
    assert task.goal_condition() == facts.goal_condition and task.subtasks == facts.subtasks
    assert task.defaults.primitive_set == facts.primitive_set
    assert facts.primitives == tuple(
        n for n in raps.primitives.PRIMITIVE_NAMES if n in task.defaults.low_level_steps
    )
    assert facts.turns_hand == (not isinstance(u.arm, OscArm))
    if control == "primitives":
        assert tuple(s.name for s in u.primitives) == facts.primitive_set
    env.close()
