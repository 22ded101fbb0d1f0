"""Demonstrations for SAC (`sac.demos`): the task's scripted primitive solution (or the planner's saved
solutions, `sac.demo_plans`), run before training, into the replay buffer (and the self-imitation store),
then optionally behaviour cloning on them."""

from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np
import torch

from raps.agents.config import TrainConfig
from raps.agents.sb3.options import Demonstrations


def add_demonstrations(model, cfg: TrainConfig, venv, run: Path) -> dict:
    """Record `cfg.sac.demos` scripted episodes on `venv` (a separate one-env VecEnv with the training
    seed: the same task; the training env's generators are untouched), clone them if `bc_steps`, and
    write what it cost and how often it succeeded to <run>/demos.json (returned too)."""
    demos = Demonstrations.of(cfg.sac)
    stats, demo_obs, demo_actions = record_demonstrations(model, cfg, demos, venv)
    venv.close()
    if demos.bc_steps:
        stats["bc"] = clone_behaviour(model, demo_obs, demo_actions, demos.bc_steps, demos.bc_learning_rate)
    (run / "demos.json").write_text(json.dumps(stats, indent=2))
    return stats


def record_demonstrations(
    model, cfg: TrainConfig, demos: Demonstrations, venv
) -> tuple[dict, np.ndarray, np.ndarray]:
    """Run the task's scripted solution `demos.episodes` times and store every transition in the replay
    buffer, as SAC's own collection would. Returns the stats and the successful episodes' observations
    and actions (what behaviour cloning fits)."""
    env = venv.envs[0].unwrapped  # the script reads the env it drives (its arm, its codec)
    scripts, sources = _scripts(cfg, demos, env)
    self_imitation = bool(cfg.sac.self_imitation)
    t0 = time.perf_counter()
    steps = low = successes = 0
    seen_obs, seen_actions = [], []
    rng = np.random.default_rng([cfg.seed, 7])  # the demonstrations' own generator (start offsets)
    for episode in range(demos.episodes):
        script = scripts[episode % len(scripts)]
        if demos.start_noise:
            venv.set_options({"start_offset": rng.uniform(-demos.start_noise, demos.start_noise, 3)})
        obs = venv.reset()
        success, episode_obs, episode_actions = False, [], []
        for action in script(env):
            action = np.asarray(action, dtype=np.float32)[None]
            next_obs, reward, dones, infos = venv.step(action)
            # On the episode's last step the VecEnv has already reset: its true last observation is here.
            stored_next = infos[0]["terminal_observation"][None] if dones[0] else next_obs
            model.replay_buffer.add(obs, stored_next, action, reward, dones, infos)
            if self_imitation:
                model.successes.record(obs, action, dones, infos, model.relevant_dims)
            episode_obs.append(obs[0])
            episode_actions.append(action[0])
            obs = next_obs
            steps += 1
            low += int(infos[0]["low_level_steps"])
            success = success or bool(infos[0]["success"])
            if dones[0]:
                break
        if self_imitation:
            model.successes.finish(0)  # a script may end before the episode's horizon
        successes += success
        if success:
            seen_obs += episode_obs
            seen_actions += episode_actions
    stats = {
        "source": sources,
        "episodes": demos.episodes,
        "successes": successes,
        "env_steps": steps,
        "low_level_steps": low,
        "seconds": round(time.perf_counter() - t0, 3),
    }
    if demos.bc_steps and not seen_obs:
        raise RuntimeError(f"none of the {demos.episodes} demonstrations succeeded: nothing to clone")
    return stats, np.asarray(seen_obs), np.asarray(seen_actions)


def _scripts(cfg: TrainConfig, demos: Demonstrations, env) -> tuple[list, list]:
    """What the demonstrations run, in turn (the scripted solution, or each plan's action sequence), and
    what they are (`scripted`, or each plan used: its file and the sha256 of its actions)."""
    if not demos.plans:
        from raps.scripted import solutions

        return [solutions()[cfg.task]], ["scripted"]
    import hashlib

    from raps.agents.sb3.options import demonstration_plans

    plans = demonstration_plans(cfg, env.horizon)[: demos.episodes]
    used = [
        {"file": p["file"], "actions_sha256": hashlib.sha256(json.dumps(p["actions"]).encode()).hexdigest()}
        for p in plans
    ]
    return [lambda _env, actions=plan["actions"]: iter(actions) for plan in plans], used


def clone_behaviour(model, obs: np.ndarray, actions: np.ndarray, steps: int, lr: float) -> dict:
    """Fit SAC's actor to the successful demonstrations: squared error of its deterministic action
    (tanh of the Gaussian's mean; full batch, its own Adam, so SAC's optimizer state starts fresh). A
    likelihood loss spends itself shrinking the std of the dimensions that never vary and underfits the
    primitive choice. Returns the error (summed over action dimensions, averaged over samples) before
    and after."""
    from stable_baselines3.common.utils import obs_as_tensor

    actor = model.actor
    obs_t = obs_as_tensor(obs, model.device)
    actions_t = torch.as_tensor(actions, device=model.device)
    opt = torch.optim.Adam(actor.parameters(), lr=lr)
    t0 = time.perf_counter()

    def error() -> torch.Tensor:
        mean, _, _ = actor.get_action_dist_params(obs_t)
        return ((torch.tanh(mean) - actions_t) ** 2).sum(-1).mean()

    first = float(error().item())
    for _ in range(steps):
        loss = error()
        opt.zero_grad(set_to_none=True)
        loss.backward()
        opt.step()
    return {
        "steps": steps,
        "mse_before": first,
        "mse_after": float(error().item()),
        "seconds": round(time.perf_counter() - t0, 3),
    }
