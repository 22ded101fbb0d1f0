"""Dreamer's training loop: episode replay, random prefill, collection with exploration, updates,
metrics, exact checkpoints (model, optimizers, replay, every generator) and evaluation."""

from __future__ import annotations

import json
import pickle
import time
from collections import Counter
from pathlib import Path

import numpy as np
import torch

from raps.agents.common import eval_usage_row, eval_usage_tag, save_video, summarize, video_env_kwargs
from raps.agents.dreamer.agent import Dreamer, DreamerConfig
from raps.train import Derived, MetricsLog, TrainConfig, latest_checkpoint, make_env


class EpisodeReplay:
    """Complete episodes; sequence t holds (obs_t, action that led to obs_t, reward, continuation)."""

    def __init__(self, seed: int):
        self.episodes: list[dict[str, np.ndarray]] = []
        self.rng = np.random.default_rng(seed)

    def add(self, episode: dict[str, np.ndarray]) -> None:
        self.episodes.append(episode)

    def __len__(self) -> int:
        return sum(len(e["reward"]) for e in self.episodes)

    def sample(self, batch: int, length: int) -> dict[str, np.ndarray]:
        out = {k: [] for k in self.episodes[0]}
        for _ in range(batch):
            ep = self.episodes[self.rng.integers(len(self.episodes))]
            n = len(ep["reward"])
            start = self.rng.integers(0, n - length + 1) if n > length else 0
            for k in out:
                out[k].append(ep[k][start : start + length])
        return {k: np.stack(v) for k, v in out.items()}


def build_agent(cfg: TrainConfig, derived: Derived, env, dcfg: DreamerConfig) -> Dreamer:
    u = env.unwrapped
    primitives = (u.codec.num_primitives, u.codec.arg_slices) if u.codec is not None else None
    obs_dim = None if cfg.obs == "pixels" else int(env.observation_space.shape[0])
    return Dreamer(
        dcfg,
        cfg.obs,
        obs_dim,
        int(env.action_space.shape[0]),
        primitives,
        derived.gamma,
        derived.horizon,
        derived.device,
        cfg.seed,
    )


def batch_shape(dcfg: DreamerConfig, derived: Derived, hybrid: bool) -> tuple[int, int]:
    """(sequences, length) of a training batch, from DreamerConfig.batch_shape (the benchmark's too)."""
    return dcfg.batch_shape(hybrid, derived.horizon)


def run_episodes(
    envs: list, agent: Dreamer | None, rng: np.random.Generator, explore: bool, frames: list | None = None
) -> list[tuple[dict, dict]]:
    """One episode in each env, in lockstep with one batched policy call per step (an env that is done
    waits for the others). agent None = uniform random actions from `rng`.
    Returns [(episode arrays, stats)] in env order."""
    a_dim = envs[0].action_space.shape[0]
    obs = [env.reset()[0] for env in envs]
    eps = [
        {"obs": [o], "action": [np.zeros(a_dim, np.float32)], "reward": [0.0], "discount": [1.0]} for o in obs
    ]
    stats = [{"return": 0.0, "success": False, "usage": [], "low_level_steps": 0} for _ in envs]
    done = [False] * len(envs)
    state = prev = None
    while not all(done):
        if agent is None:
            actions = rng.uniform(-1, 1, (len(envs), a_dim)).astype(np.float32)
        else:
            actions, state, prev = agent.act(np.stack(obs), state, prev, explore)
            actions = actions.astype(np.float32)
        for i, env in enumerate(envs):
            if done[i]:
                continue
            obs[i], reward, terminated, truncated, info = env.step(actions[i])
            done[i] = terminated or truncated
            ep, st = eps[i], stats[i]
            ep["obs"].append(obs[i])
            ep["action"].append(actions[i])
            ep["reward"].append(float(reward))
            # Truncation counts as the end for imagination: the discount head learns where episodes stop.
            ep["discount"].append(0.0 if done[i] else 1.0)
            st["return"] += reward
            st["success"] = st["success"] or bool(info["success"])
            st["usage"].append(info["primitive"])
            st["low_level_steps"] += int(info["low_level_steps"])
            if frames is not None and i == 0:
                frames += env.render()
    out = []
    for ep, st in zip(eps, stats):
        arrays = {
            k: np.asarray(v, dtype=np.uint8 if k == "obs" and v[0].dtype == np.uint8 else np.float32)
            for k, v in ep.items()
        }
        out.append((arrays, st))
    return out


def run_episode(
    env, agent: Dreamer | None, rng: np.random.Generator, explore: bool, frames: list | None = None
):
    return run_episodes([env], agent, rng, explore, frames)[0]


def _to_torch(batch: dict, device: str) -> dict:
    return {k: torch.as_tensor(v, device=device) for k, v in batch.items()}


def evaluate(agent: Dreamer, env, episodes: int) -> dict:
    results = []
    for _ in range(episodes):
        _, st = run_episode(env, agent, np.random.default_rng(0), explore=False)
        results.append((st["return"], st["success"], st["usage"]))
    return summarize(results)


def train_dreamer(cfg: TrainConfig, derived: Derived, run: Path, dcfg: DreamerConfig | None = None) -> None:
    dcfg = dcfg or cfg.dreamer
    torch.manual_seed(cfg.seed)
    envs = [make_env(cfg, derived, cfg.seed) for _ in range(derived.n_envs)]
    env = envs[0]
    eval_env = make_env(cfg, derived, cfg.seed)
    agent = build_agent(cfg, derived, env, dcfg)
    # Raw control: one usage column named after the control mode (info["primitive"] says it).
    names = [p.name for p in env.unwrapped.primitives] or [cfg.control]
    metrics = MetricsLog(run / "metrics.csv", names)
    replay = EpisodeReplay(cfg.seed)
    rng = np.random.default_rng(cfg.seed + 1)  # prefill actions
    counters = {"step": 0, "low_level_steps": 0, "usage": {}, "wall_time": 0.0, "episodes": 0}
    ckpt = latest_checkpoint(run) if cfg.resume else None
    if ckpt is not None:
        replay, counters = _restore(ckpt, agent, rng)
        print(f"resuming {run} from {ckpt.name}")
    metrics.start(keep_rows_upto=counters["step"] if ckpt is not None else None)
    from torch.utils.tensorboard import SummaryWriter

    writer = SummaryWriter(str(run / "tb"))
    batch, length = batch_shape(dcfg, derived, agent.hybrid)
    step, low, usage = counters["step"], counters["low_level_steps"], Counter(counters["usage"])
    episodes, t0, offset = counters["episodes"], time.perf_counter(), counters["wall_time"]
    window, last_train = [], {}
    bar = _progress_bar(cfg, step)
    h = derived.horizon

    def out_of_time() -> bool:
        return cfg.max_minutes is not None and offset + time.perf_counter() - t0 > 60.0 * cfg.max_minutes

    last = step >= cfg.total_steps
    while not last:
        explore_agent = None if step < dcfg.prefill else agent
        prev_step = step
        for ep, st in run_episodes(envs, explore_agent, rng, explore=True):
            replay.add(ep)
            step += len(ep["reward"]) - 1
            low += st["low_level_steps"]
            usage.update(st["usage"])
            episodes += 1
            window.append((st["return"], st["success"]))
        n = step - prev_step
        if step >= dcfg.prefill:
            every = dcfg.train_every or (1 if agent.hybrid else 5)
            for _ in range((step // every - prev_step // every) * dcfg.train_steps):
                last_train = agent.train_step(_to_torch(replay.sample(batch, length), derived.device))
        if bar is not None:
            bar.update(n)
            bar.set_postfix(success=f"{np.mean([s for _, s in window[-20:]]):.2f}")
        last = step >= cfg.total_steps or out_of_time()
        evaluated = _crossed(cfg.eval_every, h, prev_step, step) or last
        if evaluated or _crossed(cfg.log_every, h, prev_step, step):
            ev = evaluate(agent, eval_env, cfg.eval_episodes) if evaluated else None
            wall = offset + time.perf_counter() - t0
            row = {
                "env_steps": step,
                "low_level_steps": low,
                "updates": agent.updates,
                "wall_time": round(wall, 3),
                "episodes": episodes,
                "train_return": float(np.mean([r for r, _ in window])),
                "train_success": float(np.mean([s for _, s in window])),
                "eval_return": ev["return_mean"] if ev else "",
                "eval_success": ev["success"] if ev else "",
            }
            row.update({f"usage_{k}": usage.get(k, 0) for k in names})
            row.update(eval_usage_row(ev, names) if ev else {})
            metrics.append(row)
            _tensorboard(writer, row, last_train, step)
            window = []
        if _crossed(cfg.checkpoint_every, h, prev_step, step) or last:
            _checkpoint(
                run,
                step,
                agent,
                replay,
                rng,
                {
                    "step": step,
                    "low_level_steps": low,
                    "usage": dict(usage),
                    "episodes": episodes,
                    "wall_time": offset + time.perf_counter() - t0,
                },
            )
    if bar is not None:
        bar.close()
    writer.close()
    if cfg.video:
        write_video(agent, cfg, derived, run, step)


def _crossed(period: int, horizon: int, before: int, after: int) -> bool:
    """Whether a collection round took the step count past a multiple of `period` (in whole episodes)."""
    every = max(horizon, -(-period // horizon) * horizon)
    return after // every > before // every


def _progress_bar(cfg: TrainConfig, step: int):
    if not cfg.progress:
        return None
    from raps.progress import progress_bar

    return progress_bar(cfg.total_steps, step, f"dreamer {cfg.task}")


def _tensorboard(writer, row: dict, train_metrics: dict, step: int) -> None:
    for k in ("train_return", "train_success", "eval_return", "eval_success"):
        if row[k] != "":
            writer.add_scalar(f"charts/{k}", row[k], step)
    for k, v in row.items():
        if k.startswith("eval_usage_") or k == "eval_unique_primitives":
            writer.add_scalar(eval_usage_tag(k), v, step)
    for k, v in train_metrics.items():
        writer.add_scalar(k, v, step)


def _restore(ckpt: Path, agent: Dreamer, rng: np.random.Generator) -> tuple[EpisodeReplay, dict]:
    state = torch.load(ckpt / "agent.pt", weights_only=False)
    agent.load_state_dict(state["params"])
    agent.load_optim_state(state["optim"])
    with open(ckpt / "replay.pkl", "rb") as f:
        replay = pickle.load(f)
    rng.bit_generator.state = state["prefill_rng"]
    torch.set_rng_state(state["torch_rng"])
    return replay, json.loads((ckpt / "counters.json").read_text())


def _checkpoint(run: Path, step: int, agent: Dreamer, replay: EpisodeReplay, rng, counters: dict) -> None:
    path = run / "checkpoints" / f"step_{step}"
    path.mkdir(parents=True, exist_ok=True)
    torch.save(
        {
            "params": agent.state_dict(),
            "optim": agent.optim_state(),
            "prefill_rng": rng.bit_generator.state,
            "torch_rng": torch.get_rng_state(),
        },
        path / "agent.pt",
    )
    with open(path / "replay.pkl", "wb") as f:
        pickle.dump(replay, f)
    (path / "counters.json").write_text(json.dumps(counters))


def write_video(agent: Dreamer, cfg: TrainConfig, derived: Derived, run: Path, step: int) -> Path:
    env = make_env(cfg, derived, cfg.seed, **video_env_kwargs(cfg.control))
    frames: list = []
    _, st = run_episode(env, agent, np.random.default_rng(0), explore=False, frames=frames)
    return save_video(frames, run, step, st["success"])


def evaluate_checkpoint(
    cfg: TrainConfig, derived: Derived, ckpt: Path, episodes: int, video: bool, run: Path, env_kwargs: dict
) -> dict:
    env = make_env(cfg, derived, cfg.seed, **env_kwargs)
    agent = build_agent(cfg, derived, env, cfg.dreamer)
    agent.load_state_dict(torch.load(ckpt / "agent.pt", weights_only=False)["params"])
    stats = evaluate(agent, env, episodes)
    if video:
        write_video(agent, cfg, derived, run, int(ckpt.name.split("_")[1]))
    return stats
