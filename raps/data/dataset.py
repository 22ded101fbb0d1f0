"""`raps data collect / check / info`: episodes from a source written as Minari datasets, the raw
layout's replay check, and a dataset's card."""

from __future__ import annotations

import json
import os
from collections.abc import Iterator
from pathlib import Path

import numpy as np

from raps.data.episodes import (
    KITCHEN_MIXED,
    Episode,
    completed_mask,
    default_targets,
    env_task,
    kitchen_chain,
    make_env,
    run_episode,
    subtask_names,
)
from raps.data.options import Check, Collect, Info

FORMAT = "raps-data/1"
PLANS = Path(__file__).resolve().parents[2] / "docs" / "results" / "metaworld-50" / "plans"


def _minari():
    try:
        import minari
    except ImportError:
        raise ValueError(
            'raps data needs minari: pip install "raps-rl[data]" (or "minari[arrow]>=0.5,<0.6")'
        ) from None
    return minari


def use_data_path(path: Path | None) -> None:
    if path is not None:
        Path(path).mkdir(parents=True, exist_ok=True)
        os.environ["MINARI_DATASETS_PATH"] = str(Path(path).resolve())


# ---- checks of the flags, before anything is built -------------------------------------------------
def _check_collect(o: Collect) -> None:
    from raps.scripted import solutions
    from raps.suites import info

    if o.episodes < 1:
        raise ValueError(f"--episodes must be a positive integer, got {o.episodes}")
    for flag in ("arg_noise", "start_radius"):
        v = getattr(o, flag)
        if not (np.isfinite(v) and v >= 0):
            raise ValueError(f"--{flag.replace('_', '-')} must be a number >= 0, got {v}")
    suites = ("kitchen", "metaworld")
    if o.source == "policy":
        if o.policy is None:
            raise ValueError("--source policy needs --policy RUN_DIR (a run directory written by raps train)")
        return
    if o.task != KITCHEN_MIXED:
        info(o.task)  # an unknown task id raises here, naming the known ones
        if o.task.split("-", 1)[0] not in suites:
            raise ValueError(f"--task {o.task!r}: raps data collects on the suites {list(suites)}")
    if o.source == "scripted":
        allowed = [KITCHEN_MIXED, *(t for t in sorted(solutions()) if t.split("-", 1)[0] in suites)]
        if o.task not in allowed:
            raise ValueError(f"--task {o.task!r} has no scripted solution; choose one of {allowed}")
    if o.source == "plans":
        if not _plan_files(o):
            raise ValueError(
                f"--task {o.task!r} has no plan file in {_plans_dir(o)}; tasks with plans: {_plan_tasks(o)}"
            )


def _plans_dir(o: Collect) -> Path:
    return Path(o.plans) if o.plans is not None else PLANS


def _plan_tasks(o: Collect) -> list[str]:
    from raps.plan import load

    out = set()
    for p in sorted(_plans_dir(o).glob("*.json")):
        data = load(p)
        if data.get("success"):
            out.add(data["task"])
    return sorted(out)


def _plan_files(o: Collect) -> list[dict]:
    from raps.plan import load

    if not _plans_dir(o).is_dir():
        raise ValueError(f"--plans {str(_plans_dir(o))!r} is not a directory")
    plans = [load(p) for p in sorted(_plans_dir(o).glob("*.json"))]
    return [d for d in plans if d["task"] == o.task and d.get("success")]


# ---- sources ---------------------------------------------------------------------------------------
def _episodes(o: Collect, layouts: tuple[str, ...]) -> Iterator[tuple[Episode, dict]]:
    """(episode, the facts its metadata records) for each episode of the source."""
    if o.source == "policy":
        yield from _policy_episodes(o, layouts)
        return
    plans = _plan_files(o) if o.source == "plans" else None
    for i in range(o.episodes):
        seed = o.seed + i
        rng = np.random.default_rng([seed, 29])
        options, task_seed, horizon = {}, o.task_seed, None
        if o.start_radius > 0:
            offset = np.random.default_rng(seed).uniform(-o.start_radius, o.start_radius, 3)
            options["start_offset"] = [float(v) for v in offset]
        if plans is not None:
            plan = plans[i % len(plans)]
            task_seed, horizon = int(plan["task_seed"]), plan["env"].get("horizon")
            plan_offset = plan["reset"]["options"].get("start_offset")
            # The first pass over the plans replays them as found; later passes add noise and offsets.
            if i < len(plans):
                options = {} if plan_offset is None else {"start_offset": list(plan_offset)}
            elif plan_offset is not None:  # the plan's own start, moved by this episode's offset (if any)
                moved = np.asarray(plan_offset, float) + np.asarray(options.get("start_offset", [0.0] * 3))
                options = {"start_offset": [float(v) for v in moved]}
            flat = [np.asarray(a, dtype=np.float64) for a in plan["actions"]]
            targets = default_targets(o.task)

            def actions(env, obs, flat=flat):
                yield from flat

            noise = 0.0 if i < len(plans) else o.arg_noise
        elif o.task == KITCHEN_MIXED:
            targets, script = kitchen_chain(rng)

            def actions(env, obs, script=script):
                yield from script(env.unwrapped)

            noise = o.arg_noise
        else:
            from raps.scripted import solutions

            script = solutions()[o.task]
            targets = default_targets(o.task)

            def actions(env, obs, script=script):
                yield from script(env.unwrapped)

            noise = o.arg_noise
        options["targets"] = list(targets)
        options["task_seed"] = int(task_seed)
        kwargs = {} if horizon is None else {"horizon": int(horizon)}
        ep = run_episode(
            o.task,
            targets,
            actions,
            seed=seed,
            options=options,
            task_seed=task_seed,
            layouts=layouts,
            noise_rng=rng,
            arg_noise=noise,
            obs=_obs(o),
            **kwargs,
        )
        yield ep, {"task_seed": task_seed}


def _policy_episodes(o: Collect, layouts: tuple[str, ...]) -> Iterator[tuple[Episode, dict]]:
    """Rollouts of a trained run's latest checkpoint (SAC / PPO over primitives from state)."""
    from raps.data.policy import load_policy
    from raps.suites import info

    act, cfg = load_policy(Path(o.policy))
    task = cfg.task
    for i in range(o.episodes):
        seed = o.seed + i
        task_seed = int(cfg.task_seed if cfg.task_seed is not None else cfg.seed)
        options = {"targets": list(default_targets(task)), "task_seed": task_seed}
        if o.start_radius > 0:
            offset = np.random.default_rng(seed).uniform(-o.start_radius, o.start_radius, 3)
            options["start_offset"] = [float(v) for v in offset]

        def actions(env, latest):
            for _ in range(env.unwrapped.horizon):
                yield act(latest[0]["state"] if isinstance(latest[0], dict) else latest[0])

        ep = run_episode(
            task,
            default_targets(task),
            actions,
            seed=seed,
            options=options,
            task_seed=task_seed,
            layouts=layouts,
            noise_rng=np.random.default_rng([seed, 29]),
            arg_noise=0.0,
            horizon=int(cfg.horizon or info(task).horizon("primitives")),
            obs=_obs(o),
        )
        yield ep, {"task_seed": task_seed}


def _obs(o: Collect) -> str:
    return "both" if o.pixels else "state"


def _stack_obs(obs: list):
    if isinstance(obs[0], dict):
        pixels = np.stack([x["pixels"] for x in obs])
        return {"pixels": pixels, "state": _stack_obs([x["state"] for x in obs])}
    return np.stack(obs).astype(np.float32)


# ---- writing ---------------------------------------------------------------------------------------
def dataset_ids(o: Collect, task: str) -> dict[str, str]:
    stem = o.name or f"raps/{task}/{o.source}"
    layouts = ("raw", "primitives") if o.layout == "both" else (o.layout,)
    return {layout: f"{stem}-{layout}-v0" for layout in layouts}


def _stack_infos(infos: list[dict]) -> dict:
    """Per key, one array over the episode's rows (reset first); scalars as shape (1,) per row, since
    minari 0.5's Arrow storage cannot read back 0-d info entries."""
    return {k: np.stack([np.atleast_1d(np.asarray(i[k])) for i in infos]) for k in infos[0]}


def _buffer(ep: Episode, layout: str, index: int):
    from minari.data_collector import EpisodeBuffer

    obs, actions, rewards, infos = (
        (ep.raw_obs, ep.raw_actions, ep.raw_rewards, ep.raw_infos)
        if layout == "raw"
        else (ep.prim_obs, ep.prim_actions, ep.prim_rewards, ep.prim_infos)
    )
    n = len(actions)
    truncations = [False] * n
    truncations[-1] = True  # the source's episode ended (the scripts do not stop at success)
    options = {
        **ep.options,
        "primitive_completed": ep.prim_completed,
        "raw_completed": ep.raw_completed,
    }
    return EpisodeBuffer(
        id=index,
        seed=int(ep.seed),
        options=options,
        observations=_stack_obs(obs),
        actions=np.stack(actions).astype(np.float32),
        rewards=list(map(float, rewards)),
        terminations=[False] * n,
        truncations=truncations,
        infos=_stack_infos(infos),
    )


def collect(o: Collect) -> dict[str, dict]:
    """Run the source's episodes and write the asked layouts; returns {dataset id: its card}."""
    minari = _minari()
    _check_collect(o)
    use_data_path(o.data_path)
    task = o.task
    if o.source == "policy":
        from raps.data.policy import run_config

        task = run_config(Path(o.policy)).task
    ids = dataset_ids(o, task)
    existing = [d for d in ids.values() if Path(_dataset_path(d)).exists()]
    if existing:
        raise ValueError(f"dataset {existing[0]!r} already exists in {_root()}; give another --name")
    episodes, facts = [], []
    for ep, fact in _episodes(o, tuple(ids)):
        if any(len(ep.raw_actions if layout == "raw" else ep.prim_actions) == 0 for layout in ids):
            continue  # an episode without a step (a policy that ends at once) has no rows
        episodes.append(ep)
        facts.append(fact)
    if not episodes:
        raise ValueError("the source produced no episode with a step")
    out = {}
    for layout, dataset_id in ids.items():
        prim, raw = make_env(task, "primitives", facts[0]["task_seed"], 5, _obs(o)), None
        try:
            obs_space, prim_space = prim.observation_space, prim.action_space
            if layout == "raw":
                raw = make_env(task, "raw", facts[0]["task_seed"], 5, _obs(o))
                action_space = raw.action_space
            else:
                action_space = prim_space
        finally:
            prim.close()
            if raw is not None:
                raw.close()
        buffers = [_buffer(ep, layout, i) for i, ep in enumerate(episodes)]
        ds = minari.create_dataset_from_buffers(
            dataset_id,
            buffers,
            observation_space=obs_space,
            action_space=action_space,
            algorithm_name=f"raps-{o.source}",
            author="raps-rl",
            description=(
                f"{task} ({o.source}), {layout} layout: "
                + ("one row per raw control period" if layout == "raw" else "one row per primitive decision")
            ),
            data_format="arrow",
        )
        meta = _metadata(o, task, layout, ids, episodes, facts)
        ds.storage.update_metadata({"raps": json.dumps(meta)})
        out[dataset_id] = card(minari.load_dataset(dataset_id))
    return out


def _metadata(o: Collect, task: str, layout: str, ids: dict, episodes: list[Episode], facts) -> dict:
    import raps
    from raps.machine import source_commit

    return {
        "format": FORMAT,
        "task": task,
        "env_task": env_task(task),
        "suite": task.split("-", 1)[0],
        "control": "raw" if layout == "raw" else "primitives",
        "layout": layout,
        "obs": _obs(o),
        "source": o.source,
        "policy": None if o.policy is None else str(o.policy),
        "seeds": [int(ep.seed) for ep in episodes],
        "task_seeds": sorted({int(f["task_seed"]) for f in facts}),
        "arg_noise": o.arg_noise,
        "start_radius": o.start_radius,
        "subtasks": list(subtask_names(task)),
        "layouts": ids,
        "raps_version": raps.__version__,
        "commit": source_commit(),
    }


def _root() -> str:
    from minari.storage.datasets_root_dir import get_dataset_path

    return str(Path(get_dataset_path("x")).parent)


def _dataset_path(dataset_id: str) -> str:
    from minari.storage.datasets_root_dir import get_dataset_path

    return str(get_dataset_path(dataset_id))


def raps_metadata(ds) -> dict:
    raw = ds.storage.metadata.get("raps")
    if raw is None:
        raise ValueError(f"dataset {ds.spec.dataset_id!r} was not written by raps data collect")
    return json.loads(raw)


def load(dataset_id: str, data_path: Path | None = None):
    minari = _minari()
    use_data_path(data_path)
    local = sorted(minari.list_local_datasets())
    if dataset_id not in local:
        raise ValueError(f"dataset {dataset_id!r} is not in {_root()}; local datasets: {local}")
    return minari.load_dataset(dataset_id)


def card(ds) -> dict:
    """Episodes, steps, the share of episodes that completed all their targets, subtask shares."""
    meta = raps_metadata(ds)
    eps = list(ds.storage.get_episode_metadata(ds.episode_indices))
    key = "raw_completed" if meta["layout"] == "raw" else "primitive_completed"
    full = [set(e["options"][key]) >= set(e["options"]["targets"]) for e in eps]
    counts: dict[str, int] = {}
    for e in eps:
        for s in e["options"][key]:
            counts[s] = counts.get(s, 0) + 1
    return {
        "id": ds.spec.dataset_id,
        "task": meta["task"],
        "layout": meta["layout"],
        "source": meta["source"],
        "episodes": int(ds.total_episodes),
        "steps": int(ds.total_steps),
        "success_share": float(np.mean(full)),
        "subtask_completions": dict(sorted(counts.items())),
        "commit": meta["commit"],
    }


def info(o: Info) -> dict:
    return card(load(o.dataset, o.data_path))


# ---- the replay check ------------------------------------------------------------------------------
def _state(obs):
    return obs["state"] if isinstance(obs, dict) else obs


def check(o: Check) -> dict:
    """Replay each episode's raw actions under control='raw' from its recorded start; an episode is
    reproduced when the replay completes the subtasks that its primitive episode completed."""
    ds = load(o.dataset, o.data_path)
    meta = raps_metadata(ds)
    if meta["layout"] != "raw":
        raw_id = meta["layouts"].get("raw")
        if raw_id is None:
            raise ValueError(
                f"dataset {o.dataset!r} has the primitives layout and no raw twin; "
                "the check replays a raw layout (collect with --layout raw or both)"
            )
        ds = load(raw_id)
    if o.episodes is not None and o.episodes < 1:
        raise ValueError(f"--episodes must be a positive integer, got {o.episodes}")
    task, names = meta["task"], tuple(meta["subtasks"])
    rows = []
    episodes = list(ds.iterate_episodes())
    eps_meta = list(ds.storage.get_episode_metadata(ds.episode_indices))
    for episode, em in list(zip(episodes, eps_meta))[: o.episodes]:
        opts = em["options"]
        targets = set(opts["targets"])
        env = make_env(task, "raw", int(opts["task_seed"]), 10**7, meta.get("obs", "state"))
        recorded = episode.observations
        states = recorded["state"] if isinstance(recorded, dict) else recorded
        try:
            offset = opts.get("start_offset")
            reset = None if offset is None else {"start_offset": np.asarray(offset, dtype=np.float64)}
            obs, _ = env.reset(seed=int(em["seed"]), options=reset)
            first_same = bool(np.allclose(_state(obs), states[0], atol=1e-5))
            done: set[str] = set()
            for a in episode.actions:
                obs, *_ = env.step(a)
                done |= {n for n, m in zip(names, completed_mask(env, task)) if m and n in targets}
            final_same = bool(np.allclose(_state(obs), states[-1], atol=1e-4))
        finally:
            env.close()
        wanted = set(opts["primitive_completed"])
        rows.append(
            {
                "episode": int(episode.id),
                "targets": sorted(targets),
                "primitive_completed": sorted(wanted),
                "replay_completed": sorted(done),
                "reproduced": done >= wanted,
                "same_as_recorded": first_same and final_same and sorted(done) == opts["raw_completed"],
            }
        )
    share = float(np.mean([r["reproduced"] for r in rows]))
    return {
        "id": ds.spec.dataset_id,
        "episodes": len(rows),
        "reproduced_share": share,
        "same_as_recorded_share": float(np.mean([r["same_as_recorded"] for r in rows])),
        "rows": rows,
    }
