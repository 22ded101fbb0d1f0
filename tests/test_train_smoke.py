"""Training smoke tests on tiny budgets: every algorithm x control end to end, pixels, Kitchen joint
velocity, the dense reward."""

import json
import zipfile

import pytest
from tiny_run import rows, tiny

from raps.runs import latest_checkpoint
from raps.train import train

pytestmark = pytest.mark.train_smoke  # every test here trains


@pytest.mark.parametrize("algo", ["sac", "ppo", "dreamer"])
@pytest.mark.parametrize("control", ["primitives", "raw"])
def test_train_writes_every_artifact(tmp_path, algo, control):
    run = train(tiny(tmp_path / "run", algo, control, video=(control == "primitives")))
    metrics = rows(run)
    assert metrics and int(metrics[-1]["env_steps"]) >= 40
    last = metrics[-1]
    assert int(last["low_level_steps"]) > int(last["env_steps"])  # primitives and frame skip both > 1
    assert last["eval_success"] != "" and int(last["updates"]) > 0
    usage = {k: int(v) for k, v in last.items() if k.startswith("usage_")}
    assert sum(usage.values()) == int(last["env_steps"])
    cfg = json.loads((run / "config.json").read_text())
    assert cfg["config"]["algo"] == algo and cfg["derived"]["gamma"] == (
        0.8 if control == "primitives" else 0.99
    )
    assert list((run / "tb").glob("events.out.tfevents.*"))
    ckpt = latest_checkpoint(run)
    files = {p.name for p in ckpt.iterdir()}
    if algo == "dreamer":
        assert {"agent.pt", "replay.pkl", "counters.json"} <= files
    else:
        assert {"model.zip", "rng.pkl", "counters.json"} <= files and zipfile.is_zipfile(ckpt / "model.zip")
    if algo == "sac":
        assert (ckpt / "replay_buffer.pkl").exists()
    if control == "primitives":
        assert list((run / "videos").glob("*.mp4"))


def test_pixels_sac_trains(tmp_path):
    run = train(tiny(tmp_path / "pix", "sac", "primitives", obs="pixels", total=20))
    assert rows(run)


def test_sac_trains_on_kitchen_joint_velocity(tmp_path):
    run = train(tiny(tmp_path / "run", "sac", "joint_velocity", task="kitchen-microwave"))
    assert int(rows(run)[-1]["env_steps"]) == 40
    assert json.loads((run / "config.json").read_text())["config"]["control"] == "joint_velocity"


def test_dense_reward_trains_and_is_recorded(tmp_path):
    run = train(tiny(tmp_path / "run", "sac", "primitives", total=20, reward="dense"))
    assert json.loads((run / "config.json").read_text())["config"]["reward"] == "dense"
    returns = [float(r["train_return"]) for r in rows(run) if r["train_return"]]
    # Meta-World's shaped reward: fractional returns, unlike the sparse reward's whole numbers.
    assert returns and all(0.0 < r < 50.0 and r != round(r) for r in returns)


def test_ppo_counts_gradient_steps_as_the_other_algorithms_do(tmp_path):
    # tiny: 2 envs x 10 steps a rollout in minibatches of 10 (n_minibatches 2), one epoch: 2 steps a rollout.
    run = train(tiny(tmp_path / "ppo", "ppo", "primitives", total=40))
    last = rows(run)[-1]
    assert [(int(r["env_steps"]), int(r["updates"])) for r in rows(run)] == [(20, 2), (40, 4)]  # 2 a rollout
    assert last["updates"] == "4"
