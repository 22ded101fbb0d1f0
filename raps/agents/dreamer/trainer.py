"""Dreamer's training loop: episode replay, random prefill, collection with exploration, updates,
exact checkpoints (model, optimizers, replay, every generator) and evaluation. The run's bookkeeping
(metrics, TensorBoard, progress, counters, when to evaluate and checkpoint) is the `RunRecorder`'s."""

from __future__ import annotations

import pickle
from pathlib import Path

import numpy as np
import torch

from raps.agents.common import (
    eval_start_offsets,
    eval_video_name,
    make_env,
    make_recorder,
    save_video,
    summarize,
    video_env_kwargs,
)
from raps.agents.config import Derived, TrainConfig
from raps.agents.dreamer.agent import Dreamer, DreamerConfig
from raps.runs import TensorBoardScalars, checkpoint_step, latest_checkpoint, read_counters, resume_file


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
    envs: list,
    agent: Dreamer | None,
    rng: np.random.Generator,
    explore: bool,
    frames: list | None = None,
    options: list[dict | None] | None = None,
) -> list[tuple[dict, dict]]:
    """One episode in each env, in lockstep with one batched policy call per step (an env that is done
    waits for the others). agent None = uniform random actions from `rng`; `options`: each env's reset
    options. Returns [(episode arrays, stats)] in env order."""
    a_dim = envs[0].action_space.shape[0]
    options = options or [None] * len(envs)
    obs = [env.reset(options=opt)[0] for env, opt in zip(envs, options, strict=True)]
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
            if "completed_tasks" in info:
                st["completed_tasks"] = info["completed_tasks"]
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
    env,
    agent: Dreamer | None,
    rng: np.random.Generator,
    explore: bool,
    frames: list | None = None,
    options: dict | None = None,
):
    return run_episodes([env], agent, rng, explore, frames, [options])[0]


def _to_torch(batch: dict, device: str) -> dict:
    return {k: torch.as_tensor(v, device=device) for k, v in batch.items()}


def evaluate(agent: Dreamer, env, episodes: int, starts: list | None = None, seed: int | None = None) -> dict:
    """Deterministic-policy episodes; episode i starts from the hand offset `starts[i]`
    (`eval_start_offsets`; None: the task's own reset). `seed`: the task's generator is re-seeded first,
    so that every evaluation draws the same initial states where the task randomizes them (robosuite)."""
    if seed is not None:
        env.unwrapped.task.seed(seed)
    results, completed = [], []
    for i in range(episodes):
        options = None if starts is None else {"start_offset": starts[i]}
        # The latent samples of an evaluation come from a generator of its own (seeded per episode), not
        # torch's global one that training draws from: how often a run evaluates never changes what it
        # learns, and an evaluation's result depends on the policy alone.
        with torch.random.fork_rng(devices=[]):
            torch.manual_seed(i)
            _, st = run_episode(env, agent, np.random.default_rng(0), explore=False, options=options)
        results.append((st["return"], st["success"], st["usage"]))
        if "completed_tasks" in st:
            completed.append(st["completed_tasks"])
    return summarize(results, completed)


class DreamerLearner:
    """The recorder's view of Dreamer: evaluation on `eval_env`, updates, and checkpoint files (model and
    optimizers, replay, the prefill generator and torch's)."""

    resume_files = ("replay.pkl",)

    def __init__(
        self,
        agent: Dreamer,
        replay: EpisodeReplay,
        rng: np.random.Generator,
        eval_env,
        episodes: int,
        starts: list | None = None,
        seed: int | None = None,
        envs: list = (),
    ):
        self.agent, self.replay, self.rng = agent, replay, rng
        self.eval_env, self.episodes, self.starts, self.seed = eval_env, episodes, starts, seed
        self.envs = list(envs)  # the collection envs, whose task generators a checkpoint saves

    def evaluate(self) -> dict:
        return evaluate(self.agent, self.eval_env, self.episodes, self.starts, seed=self.seed)

    def updates(self) -> int:
        return self.agent.updates

    def save_policy(self, path: Path) -> None:
        raise NotImplementedError("Dreamer runs keep no best policy (raps eval --checkpoint latest)")

    def save_checkpoint(self, path: Path) -> dict:
        torch.save(
            {
                "params": self.agent.state_dict(),
                "optim": self.agent.optim_state(),
                "prefill_rng": self.rng.bit_generator.state,
                "torch_rng": torch.get_rng_state(),
                # Between rounds: each env's next reset draws from here (robosuite's placements).
                "task_rngs": [e.unwrapped.task.rng_state() for e in self.envs],
            },
            path / "agent.pt",
        )
        with open(path / "replay.pkl", "wb") as f:
            pickle.dump(self.replay, f)
        return {}


def train_dreamer(cfg: TrainConfig, derived: Derived, run: Path, dcfg: DreamerConfig | None = None) -> None:
    """Collect one episode per env (random actions during the prefill), train on replayed batches, and
    hand each collection round's end to the recorder, until the run's steps or time are used up."""
    dcfg = dcfg or cfg.dreamer
    torch.manual_seed(cfg.seed)
    envs = [make_env(cfg, derived, cfg.seed) for _ in range(derived.n_envs)]
    for i, env in enumerate(envs):  # as SB3 seeds its envs: where resets draw a state (robosuite),
        env.unwrapped.task.seed(cfg.seed + i)  # each env its own stream; fixed-goal suites ignore it
    eval_env = make_env(cfg, derived, cfg.seed)
    agent = build_agent(cfg, derived, envs[0], dcfg)
    replay = EpisodeReplay(cfg.seed)
    rng = np.random.default_rng(cfg.seed + 1)  # prefill actions
    ckpt = latest_checkpoint(run) if cfg.resume else None
    counters = None
    if ckpt is not None:
        replay, counters = _restore(ckpt, agent, rng, envs), read_counters(ckpt)
        print(f"resuming {run} from {ckpt.name}")
    # Raw control: one usage column named after the control mode (info["primitive"] says it).
    names = [p.name for p in envs[0].unwrapped.primitives] or [cfg.control]
    scalars = TensorBoardScalars(run / "tb")
    starts = eval_start_offsets(cfg, cfg.eval_episodes)
    learner = DreamerLearner(
        agent, replay, rng, eval_env, cfg.eval_episodes, starts, seed=cfg.seed, envs=envs
    )
    # Periods are rounded to whole episodes (a collection round is one episode in each env).
    recorder = make_recorder(
        cfg,
        run,
        names,
        learner,
        scalars,
        counters,
        unit=derived.horizon,
        keep_best=False,
    )
    batch, length = batch_shape(dcfg, derived, agent.hybrid)
    step = counters["step"] if counters is not None else 0
    recorder.start_progress(step)
    last = step >= cfg.total_steps
    while not last:
        explore_agent = None if step < dcfg.prefill else agent
        prev_step = step
        for ep, st in run_episodes(envs, explore_agent, rng, explore=True):
            replay.add(ep)
            step += len(ep["reward"]) - 1
            recorder.add_steps(st["low_level_steps"], st["usage"])
            recorder.end_episode(st["return"], st["success"])
        if step >= dcfg.prefill:
            every = dcfg.train_every or (1 if agent.hybrid else 5)
            for _ in range((step // every - prev_step // every) * dcfg.train_steps):
                batch_data = _to_torch(replay.sample(batch, length), derived.device)
                for key, value in agent.train_step(batch_data).items():
                    scalars.record(key, value)  # the latest update's losses, written with the next row
        recorder.advance_progress(step - prev_step)
        last = step >= cfg.total_steps or recorder.out_of_time()
        recorder.boundary(step, since=prev_step, final=last)
        if recorder.interrupted is not None:
            break  # stopped by SIGTERM, after a checkpoint at this step
    recorder.close_progress()
    scalars.close()
    if cfg.video and recorder.interrupted is None:
        write_video(agent, cfg, derived, run, step)
    recorder.raise_if_interrupted()


def _restore(ckpt: Path, agent: Dreamer, rng: np.random.Generator, envs: list = ()) -> EpisodeReplay:
    """Load a checkpoint's model, optimizers and generators into `agent`, `rng` and the collection
    `envs`' tasks; returns its replay."""
    state = torch.load(ckpt / "agent.pt", weights_only=False)
    agent.load_state_dict(state["params"])
    agent.load_optim_state(state["optim"])
    with open(resume_file(ckpt, "replay.pkl"), "rb") as f:
        replay = pickle.load(f)
    rng.bit_generator.state = state["prefill_rng"]
    torch.set_rng_state(state["torch_rng"])
    for env, saved in zip(envs, state.get("task_rngs", []), strict=False):
        env.unwrapped.task.set_rng_state(saved)
    return replay


def write_video(
    agent: Dreamer, cfg: TrainConfig, derived: Derived, run: Path, step: int, env_kwargs=None, name=None
) -> Path:
    env = make_env(cfg, derived, cfg.seed, **(env_kwargs or {}), **video_env_kwargs(cfg.control))
    frames: list = []
    _, st = run_episode(env, agent, np.random.default_rng(0), explore=False, frames=frames)
    return save_video(frames, run, step, st["success"], name)


def evaluate_checkpoint(
    cfg: TrainConfig, derived: Derived, ckpt: Path, episodes: int, video: bool, run: Path, env_kwargs: dict
) -> dict:
    env = make_env(cfg, derived, cfg.seed, **env_kwargs)
    agent = build_agent(cfg, derived, env, cfg.dreamer)
    agent.load_state_dict(torch.load(ckpt / "agent.pt", weights_only=False)["params"])
    stats = evaluate(agent, env, episodes, eval_start_offsets(cfg, episodes), seed=cfg.seed)
    if video:
        step = checkpoint_step(ckpt)
        write_video(agent, cfg, derived, run, step, env_kwargs, eval_video_name(step, env_kwargs, cfg.seed))
    return stats
