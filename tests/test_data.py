"""`raps data`: offline datasets in Minari's format (raw and primitive layouts), the raw replay check,
the sources (scripted, plans, a trained policy) and the errors of bad input."""

import json

import numpy as np
import pytest

import raps

minari = pytest.importorskip("minari")

from raps.cli import main  # noqa: E402
from raps.data import Check, Collect, Info, check, collect, info  # noqa: E402
from raps.data.episodes import KITCHEN_SUBTASKS  # noqa: E402


@pytest.fixture(scope="module")
def kitchen(tmp_path_factory):
    """Two mixed Kitchen episodes in both layouts."""
    path = tmp_path_factory.mktemp("data")
    cards = collect(Collect(task="kitchen-mixed", episodes=2, seed=3, data_path=path))
    return path, cards


def test_kitchen_layouts_load_with_minari(kitchen):
    path, cards = kitchen
    raw_id, prim_id = "raps/kitchen-mixed/scripted-raw-v0", "raps/kitchen-mixed/scripted-primitives-v0"
    assert set(cards) == {raw_id, prim_id}
    raw, prim = minari.load_dataset(raw_id), minari.load_dataset(prim_id)
    assert raw.total_episodes == prim.total_episodes == 2
    assert raw.action_space.shape == (7,)  # Kitchen's raw action: hand delta, rotation, gripper
    assert prim.action_space.shape == raps.make("kitchen-microwave", obs="state").action_space.shape
    assert raw.observation_space.shape == prim.observation_space.shape
    # Several raw control periods per decision.
    assert raw.total_steps > 3 * prim.total_steps
    for r, p in zip(raw.iterate_episodes(), prim.iterate_episodes()):
        assert r.observations.shape == (len(r.actions) + 1, *raw.observation_space.shape)
        assert np.all(np.abs(r.actions) <= 1.0)
        assert r.infos["completed"].shape == (len(r.actions) + 1, len(KITCHEN_SUBTASKS))
        assert p.infos["args"].shape[0] == len(p.actions) + 1
        assert r.truncations[-1] and not r.terminations.any()
        # Both layouts start from the same recorded state.
        np.testing.assert_allclose(r.observations[0], p.observations[0], atol=1e-6)
        # Every decision has raw rows.
        assert sorted(set(r.infos["decision"][1:, 0])) == list(range(len(p.actions)))
    for dataset_id in (raw_id, prim_id):
        meta = json.loads(minari.load_dataset(dataset_id).storage.metadata["raps"])
        assert meta["task"] == "kitchen-mixed" and meta["suite"] == "kitchen"
        assert meta["source"] == "scripted" and meta["seeds"] == [3, 4]
        assert meta["control"] == ("raw" if "raw" in dataset_id else "primitives")
        assert "commit" in meta
    eps = list(prim.storage.get_episode_metadata(prim.episode_indices))
    for e in eps:  # 2-4 distinct subtasks per episode, from a seeded start offset
        targets = e["options"]["targets"]
        assert 2 <= len(targets) <= 4 and len(set(targets)) == len(targets)
        assert len(e["options"]["start_offset"]) == 3


def test_kitchen_replay_check(kitchen):
    path, _ = kitchen
    r = check(Check("raps/kitchen-mixed/scripted-primitives-v0", data_path=path))
    assert r["id"] == "raps/kitchen-mixed/scripted-raw-v0" and r["episodes"] == 2
    assert r["same_as_recorded_share"] == 1.0  # the raw replay is deterministic
    assert 0.0 <= r["reproduced_share"] <= 1.0
    card = info(Info("raps/kitchen-mixed/scripted-raw-v0", data_path=path))
    assert card["episodes"] == 2 and card["layout"] == "raw"


def test_metaworld_scripted_replay_share(tmp_path, capsys):
    assert (
        main(
            ["data", "collect", "--task", "metaworld-drawer-close", "--episodes", "2"]
            + ["--arg-noise", "0", "--data-path", str(tmp_path)]
        )
        == 0
    )
    assert "wrote raps/metaworld-drawer-close/scripted-raw-v0: 2 episodes" in capsys.readouterr().out
    r = check(Check("raps/metaworld-drawer-close/scripted-raw-v0", data_path=tmp_path))
    assert r["reproduced_share"] >= 0.5
    prim = minari.load_dataset("raps/metaworld-drawer-close/scripted-primitives-v0")
    assert prim.action_space.shape == raps.make("metaworld-drawer-close", obs="state").action_space.shape
    assert minari.load_dataset("raps/metaworld-drawer-close/scripted-raw-v0").action_space.shape == (4,)


def test_plans_source(tmp_path):
    cards = collect(
        Collect(
            task="metaworld-button-press", source="plans", episodes=1, layout="primitives", data_path=tmp_path
        )
    )
    (card,) = cards.values()
    assert card["source"] == "plans" and card["episodes"] == 1
    assert card["success_share"] == 1.0  # the committed plan replays as found


def test_bad_input_names_value_and_allowed(tmp_path, capsys):
    with pytest.raises(
        ValueError, match=r"'metaworld-reach' has no scripted solution; choose one of \[.*kitchen-mixed"
    ):
        collect(Collect(task="metaworld-reach", data_path=tmp_path))
    with pytest.raises(ValueError, match="--episodes must be a positive integer, got 0"):
        collect(Collect(episodes=0, data_path=tmp_path))
    with pytest.raises(ValueError, match="--arg-noise must be a number >= 0, got -1"):
        collect(Collect(arg_noise=-1.0, data_path=tmp_path))
    with pytest.raises(ValueError, match="--source policy needs --policy RUN_DIR"):
        collect(Collect(source="policy", data_path=tmp_path))
    # bin-picking: the one task no committed plan solves (docs/results/metaworld-50/PLANS.md)
    no_plan = r"'metaworld-bin-picking' has no plan file in .*; tasks with plans: "
    with pytest.raises(ValueError, match=no_plan):
        collect(Collect(task="metaworld-bin-picking", source="plans", data_path=tmp_path))
    assert main(["data", "check", "raps/none-v0", "--data-path", str(tmp_path)]) == 2
    assert "dataset 'raps/none-v0' is not in" in capsys.readouterr().err
    with pytest.raises(ValueError, match="is not a run directory"):
        collect(Collect(source="policy", policy=tmp_path, data_path=tmp_path))


def test_policy_source(tmp_path):
    from tiny_run import tiny

    from raps.train import train

    run = train(tiny(tmp_path / "run", "sac", "primitives", total=20))
    cards = collect(Collect(source="policy", policy=run, episodes=1, data_path=tmp_path / "data"))
    assert set(cards) == {
        "raps/metaworld-drawer-close/policy-raw-v0",
        "raps/metaworld-drawer-close/policy-primitives-v0",
    }
    prim = cards["raps/metaworld-drawer-close/policy-primitives-v0"]
    assert prim["episodes"] == 1 and prim["steps"] == 5  # the run's horizon


def test_pixels_option(tmp_path):
    collect(
        Collect(
            task="metaworld-drawer-close", episodes=1, layout="primitives", pixels=True, data_path=tmp_path
        )
    )
    ds = minari.load_dataset("raps/metaworld-drawer-close/scripted-primitives-v0")
    (episode,) = ds.iterate_episodes()
    n = len(episode.actions) + 1
    assert episode.observations["pixels"].shape == (n, 64, 64, 3)
    assert episode.observations["pixels"].dtype == np.uint8
    assert episode.observations["state"].shape == (n, 39)


def test_later_passes_over_a_plan_found_from_an_offset_start_begin_there_moved(monkeypatch):
    from raps.data import dataset

    plan = {"task_seed": 42, "env": {"horizon": 5}, "reset": {"options": {"start_offset": [0.01, 0.0, 0.0]}}}
    plan["actions"] = [[0.0] * 25]
    monkeypatch.setattr(dataset, "_plan_files", lambda o: [plan])
    starts = []
    monkeypatch.setattr(
        dataset, "run_episode", lambda *a, options, **k: starts.append(options["start_offset"])
    )
    o = Collect(
        task="metaworld-button-press", source="plans", episodes=3, start_radius=0.02, layout="primitives"
    )
    list(dataset._episodes(o, ("primitives",)))
    assert starts[0] == [0.01, 0.0, 0.0]  # the first pass: as found
    for start in starts[1:]:  # then the plan's start moved by each episode's seeded offset
        assert start != starts[0] and all(abs(v - p) <= 0.02 for v, p in zip(start, starts[0]))
