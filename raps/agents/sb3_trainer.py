"""Training loop glue for the SB3 agents: envs, metrics, checkpoints, evaluation and videos."""

from __future__ import annotations

import json
import pickle
import shutil
import time
from collections import Counter
from pathlib import Path

import numpy as np
import torch
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.logger import configure
from stable_baselines3.common.vec_env import DummyVecEnv, VecFrameStack

from raps.agents.common import eval_usage_row, eval_usage_tag, save_video, summarize, video_env_kwargs
from raps.agents.sb3 import make_ppo, make_sac
from raps.train import (
    Derived,
    MetricsLog,
    RandomStart,
    TrainConfig,
    latest_checkpoint,
    make_env,
    rng_state,
    set_rng_state,
)


def make_vec_env(
    cfg: TrainConfig, derived: Derived, n_envs: int, seed: int, training: bool = False, **env_kwargs
):
    """DummyVecEnv of `n_envs` RapsEnvs (+ frame stack for pixels). On 2 cores a subprocess per env
    costs more than it saves; the sim step itself releases nothing to overlap. Training envs get the
    config's exploring starts (`start_noise`), each from its own generator."""

    def build(i: int):
        env = make_env(cfg, derived, seed, **env_kwargs)
        if cfg.algo == "sac" and cfg.sac.her:
            from raps.agents.her import GoalObservation

            env = GoalObservation(env)
        if training and cfg.start_noise:
            return RandomStart(env, cfg.start_noise, [seed, 11, i], cfg.start_fraction)
        return env

    venv = DummyVecEnv([lambda i=i: build(i) for i in range(n_envs)])
    if cfg.obs == "pixels" and cfg.frame_stack > 1:
        venv = VecFrameStack(venv, cfg.frame_stack)
    return venv


def evaluate(model, venv, episodes: int, frames: list | None = None) -> dict:
    """Deterministic-policy episodes on `venv` (one env). Returns return/success stats and usage."""
    results = []
    for _ in range(episodes):
        obs = venv.reset()
        done, ret, success, used = False, 0.0, False, []
        while not done:
            action, _ = model.predict(obs, deterministic=True)
            obs, reward, dones, infos = venv.step(action)
            ret += float(reward[0])
            success = success or bool(infos[0]["success"])
            used.append(infos[0]["primitive"])
            done = bool(dones[0])
            if frames is not None:
                frames += _base_env(venv).render()
        results.append((ret, success, used))
    return summarize(results)


def _start_wrappers(venv) -> list[RandomStart]:
    while hasattr(venv, "venv"):
        venv = venv.venv
    return [e for e in venv.envs if isinstance(e, RandomStart)]


def _save_rng(model, venv) -> dict:
    state = rng_state(model.action_space)
    state["starts"] = [w.state_before_reset for w in _start_wrappers(venv)]
    return state


def _load_rng(state: dict, model, venv) -> None:
    set_rng_state(state, model.action_space)
    for wrapper, saved in zip(_start_wrappers(venv), state.get("starts", []), strict=False):
        wrapper.rng.bit_generator.state = saved


def _base_env(venv):
    while hasattr(venv, "venv"):
        venv = venv.venv
    return venv.envs[0].unwrapped


class RunCallback(BaseCallback):
    """Counts low-level steps and primitive usage, writes metrics rows, evaluates and checkpoints at
    episode/rollout boundaries (between updates, so that resume is exact)."""

    def __init__(
        self,
        cfg: TrainConfig,
        derived: Derived,
        run: Path,
        metrics: MetricsLog,
        eval_venv,
        counters: dict | None,
    ):
        super().__init__()
        self.cfg, self.derived, self.run, self.metrics, self.eval_venv = cfg, derived, run, metrics, eval_venv
        c = counters or {}
        self.low_level_steps = c.get("low_level_steps", 0)
        self.usage = Counter(c.get("usage", {}))
        self.wall_offset = c.get("wall_time", 0.0)
        self.last_eval = c.get("last_eval", {"return_mean": "", "success": ""})
        self.episodes = c.get("episodes", 0)
        #: The best evaluation so far (success, then return), whose policy is in <run>/best. On resume the
        #: saved one counts, even if it came after the checkpoint: it is the best policy this run had.
        saved = run / "best" / "eval.json"
        self.best = json.loads(saved.read_text()) if saved.exists() else c.get("best")
        self.window: list[tuple[float, bool]] = []
        self._ep_return = np.zeros(derived.n_envs)
        self._ep_success = np.zeros(derived.n_envs, dtype=bool)
        self._t0 = time.perf_counter()
        self.bar = None
        self.start_step = -1
        self.out_of_time = False
        self.done_step = c.get("step", -1)

    def elapsed(self) -> float:
        return self.wall_offset + time.perf_counter() - self._t0

    def _round(self, every: int) -> int:
        q = self.derived.quantum
        return max(q, -(-every // q) * q)

    def _on_training_start(self) -> None:
        self.start_step = self.model.num_timesteps
        if self.cfg.progress:
            from raps.progress import progress_bar

            self.bar = progress_bar(
                self.cfg.total_steps, self.model.num_timesteps, f"{self.cfg.algo} {self.cfg.task}"
            )

    def _on_step(self) -> bool:
        infos, rewards, dones = self.locals["infos"], self.locals["rewards"], self.locals["dones"]
        for i, info in enumerate(infos):
            self.low_level_steps += int(info["low_level_steps"])
            self.usage[info["primitive"]] += 1
            self._ep_return[i] += float(rewards[i])
            self._ep_success[i] |= bool(info["success"])
            if dones[i]:
                self.window.append((self._ep_return[i], bool(self._ep_success[i])))
                self.episodes += 1
                self._ep_return[i], self._ep_success[i] = 0.0, False
        if self.out_of_time:
            return False
        if self.bar is not None:
            self.bar.update(len(infos))
            if self.window:
                self.bar.set_postfix(success=f"{np.mean([s for _, s in self.window[-20:]]):.2f}")
        return True

    def _on_rollout_start(self) -> None:
        # Called after the previous update: the state here is what a resumed run starts from.
        step = self.model.num_timesteps
        budget = self.cfg.max_minutes
        # Never at step 0: a run stops at an episode boundary it reached, with a checkpoint to resume from.
        if (
            budget is not None
            and step > 0
            and step % self.derived.quantum == 0
            and self.elapsed() > 60.0 * budget
        ):
            self.boundary(step, final=True)  # wrap up here; the next step tells SB3 to stop
            self.out_of_time = True
            return
        self.boundary(step)

    def _on_training_end(self) -> None:
        if self.bar is not None:
            self.bar.close()

    def boundary(self, step: int, final: bool = False) -> None:
        # A resumed run starts at its checkpoint's boundary, which was already handled before saving.
        if step == 0 or step % self.derived.quantum or (step == self.start_step and not final):
            return
        if final and step == self.done_step:
            return
        evaluated = False
        if final or step % self._round(self.cfg.eval_every) == 0:
            self.last_eval = evaluate(self.model, self.eval_venv, self.cfg.eval_episodes)
            evaluated = True
            self.keep_if_best(step)
        if final or step % self._round(self.cfg.log_every) == 0 or evaluated:
            self.write_row(step, evaluated)
        if final or step % self._round(self.cfg.checkpoint_every) == 0:
            self.checkpoint(step)
        self.done_step = step

    def keep_if_best(self, step: int) -> None:
        """Save the policy to <run>/best when this evaluation beats every earlier one (higher success;
        at equal success, higher return): training can lose a policy it had found."""
        ev = self.last_eval
        score = (float(ev["success"]), float(ev["return_mean"]))
        if self.best is not None and score <= (self.best["success"], self.best["return_mean"]):
            return
        self.best = {"step": step, "success": score[0], "return_mean": score[1], "wall_time": self.elapsed()}
        # Written aside and swapped in whole: <run>/best never holds a policy with another's scores.
        best, fresh, old = self.run / "best", self.run / "best.tmp", self.run / "best.old"
        shutil.rmtree(fresh, ignore_errors=True)
        fresh.mkdir()
        self.model.save(fresh / "model.zip")
        (fresh / "eval.json").write_text(json.dumps(self.best, indent=2))
        if best.exists():
            best.rename(old)
        fresh.rename(best)
        shutil.rmtree(old, ignore_errors=True)

    def write_row(self, step: int, evaluated: bool) -> None:
        train_ret = float(np.mean([r for r, _ in self.window])) if self.window else ""
        train_succ = float(np.mean([s for _, s in self.window])) if self.window else ""
        updates = int(getattr(self.model, "_n_updates", 0))
        row = {
            "env_steps": step,
            "low_level_steps": self.low_level_steps,
            "updates": updates,
            "wall_time": round(self.elapsed(), 3),
            "episodes": self.episodes,
            "train_return": train_ret,
            "train_success": train_succ,
            "eval_return": self.last_eval["return_mean"] if evaluated else "",
            "eval_success": self.last_eval["success"] if evaluated else "",
        }
        for name in self.usage_names():
            row[f"usage_{name}"] = self.usage.get(name, 0)
        if evaluated:
            row.update(eval_usage_row(self.last_eval, self.usage_names()))
        self.metrics.append(row)
        log = self.model.logger
        for key in ("train_return", "train_success", "eval_return", "eval_success"):
            if row[key] != "":
                log.record(f"charts/{key}", row[key])
        for key in self.metrics.eval_usage_columns if evaluated else ():
            log.record(eval_usage_tag(key), row[key])
        log.record("charts/low_level_steps", self.low_level_steps)
        log.record("charts/steps_per_second", step / max(self.elapsed(), 1e-9))
        log.dump(step)
        self.window = []

    def usage_names(self) -> list[str]:
        return [c.removeprefix("usage_") for c in self.metrics.usage_columns]

    def counters(self, step: int) -> dict:
        return {
            "step": step,
            "low_level_steps": self.low_level_steps,
            "usage": dict(self.usage),
            "wall_time": self.elapsed(),
            "last_eval": self.last_eval,
            "episodes": self.episodes,
            "best": self.best,
            # What resume checks the restored model against (SB3 only warns on an attribute it cannot load).
            "self_imitation_store": len(getattr(self.model, "successes", ())),
        }

    def checkpoint(self, step: int) -> None:
        path = self.run / "checkpoints" / f"step_{step}"
        path.mkdir(parents=True, exist_ok=True)
        self.model.save(path / "model.zip")
        if hasattr(self.model, "replay_buffer") and self.model.replay_buffer is not None:
            self.model.save_replay_buffer(path / "replay_buffer.pkl")
        with open(path / "rng.pkl", "wb") as f:
            pickle.dump(_save_rng(self.model, self.model.get_env()), f)
        (path / "counters.json").write_text(json.dumps(self.counters(step)))


def _build(cfg: TrainConfig, derived: Derived, venv):
    if cfg.algo == "sac":
        return make_sac(cfg.sac, venv, cfg.obs, derived.gamma, cfg.seed, derived.device)
    return make_ppo(cfg.ppo, venv, cfg.obs, derived.gamma, cfg.seed, derived.device)


def algo_class(algo: str):
    from stable_baselines3 import PPO

    from raps.agents.sb3 import PrimitiveSAC

    return {"sac": PrimitiveSAC, "ppo": PPO}[algo]


def train_sb3(cfg: TrainConfig, derived: Derived, run: Path) -> None:
    torch.set_num_threads(max(1, torch.get_num_threads()))
    venv = make_vec_env(cfg, derived, derived.n_envs, cfg.seed, training=True)
    eval_venv = make_vec_env(cfg, derived, 1, cfg.seed)
    # Raw control: one usage column named after the control mode (info["primitive"] says it).
    names = [p.name for p in _base_env(venv).primitives] or [cfg.control]
    metrics = MetricsLog(run / "metrics.csv", names)
    ckpt = latest_checkpoint(run) if cfg.resume else None
    counters = None
    if ckpt is not None:
        model = algo_class(cfg.algo).load(ckpt / "model.zip", env=venv, device=derived.device)
        if (ckpt / "replay_buffer.pkl").exists():
            model.load_replay_buffer(ckpt / "replay_buffer.pkl")
        counters = json.loads((ckpt / "counters.json").read_text())
        with open(ckpt / "rng.pkl", "rb") as f:
            _load_rng(pickle.load(f), model, venv)
        metrics.start(keep_rows_upto=counters["step"])
        print(f"resuming {run} from {ckpt.name}")
    else:
        if cfg.resume:
            print(f"no complete checkpoint in {run}: starting from scratch")
        model = _build(cfg, derived, venv)
        metrics.start(keep_rows_upto=None)
    if cfg.algo == "sac":
        # Set from the config on every start (also on resume: SB3 does not save class attributes).
        model.primitive_explore = cfg.sac.primitive_explore
        model.n_primitives = len(_base_env(venv).primitives)
        codec = _base_env(venv).codec
        model.arg_slices = tuple(codec.arg_slices) if codec is not None else ()
        model.self_imitation = cfg.sac.self_imitation
        model.self_imitation_filter = cfg.sac.self_imitation_filter
        if counters is not None:
            saved = counters.get("self_imitation_store", 0)
            if len(model.successes) != saved:
                raise RuntimeError(
                    f"{ckpt}: the self-imitation store holds {len(model.successes)} transitions, the "
                    f"checkpoint saved {saved}; the model did not load completely"
                )
            model.successes.drop_partial_episodes()  # the envs start new episodes on resume
    model.set_logger(configure(str(run / "tb"), ["tensorboard"]))
    callback = RunCallback(cfg, derived, run, metrics, eval_venv, counters)
    if cfg.algo == "sac" and cfg.sac.demos and ckpt is None:
        # After the callback exists, so that the recorded wall-clock includes the demonstrations.
        stats, demo_obs, demo_actions = add_demonstrations(model, cfg, derived)
        if cfg.sac.bc_steps:
            stats["bc"] = clone_behaviour(
                model, demo_obs, demo_actions, cfg.sac.bc_steps, cfg.sac.bc_learning_rate
            )
        (run / "demos.json").write_text(json.dumps(stats, indent=2))
    # Whole episodes (and PPO rollouts) only, so that the last checkpoint is an exact resume point.
    total = -(-cfg.total_steps // derived.quantum) * derived.quantum
    remaining = total - model.num_timesteps
    if remaining > 0:
        model.learn(remaining, callback=callback, reset_num_timesteps=False, log_interval=10**9)
    callback.boundary(model.num_timesteps, final=True)
    if cfg.video:
        write_video(model, cfg, derived, run, model.num_timesteps)
    venv.close()
    eval_venv.close()


def add_demonstrations(model, cfg: TrainConfig, derived: Derived) -> tuple[dict, np.ndarray, np.ndarray]:
    """Run the task's scripted solution `cfg.sac.demos` times on a separate env with the training seed
    (the same task; the training env's generators are untouched) and store every transition in the
    replay buffer, as SAC's own collection would. Returns what it cost and how often it succeeded."""
    from raps.scripted import solutions

    script = solutions()[cfg.task]
    venv = make_vec_env(cfg, derived, 1, cfg.seed)
    env = _base_env(venv)
    t0 = time.perf_counter()
    steps = low = successes = 0
    seen_obs, seen_actions = [], []  # of the successful demonstrations: what behaviour cloning fits
    noise = cfg.sac.demo_start_noise
    rng = np.random.default_rng([cfg.seed, 7])  # the demonstrations' own generator (start offsets)
    for _ in range(cfg.sac.demos):
        if noise:
            venv.set_options({"start_offset": rng.uniform(-noise, noise, 3)})
        obs = venv.reset()
        success, episode_obs, episode_actions = False, [], []
        for action in script(env):
            action = np.asarray(action, dtype=np.float32)[None]
            next_obs, reward, dones, infos = venv.step(action)
            # On the episode's last step the VecEnv has already reset: its true last observation is here.
            stored_next = infos[0]["terminal_observation"][None] if dones[0] else next_obs
            model.replay_buffer.add(obs, stored_next, action, reward, dones, infos)
            if cfg.sac.self_imitation:
                model.successes.record(obs, action, dones, infos, model.relevant_dims)
            episode_obs.append(obs[0])
            episode_actions.append(action[0])
            obs = next_obs
            steps += 1
            low += int(infos[0]["low_level_steps"])
            success = success or bool(infos[0]["success"])
            if dones[0]:
                break
        if cfg.sac.self_imitation:
            model.successes.finish(0)  # a script may end before the episode's horizon
        successes += success
        if success:
            seen_obs += episode_obs
            seen_actions += episode_actions
    venv.close()
    stats = {
        "episodes": cfg.sac.demos,
        "successes": successes,
        "env_steps": steps,
        "low_level_steps": low,
        "seconds": round(time.perf_counter() - t0, 3),
    }
    if cfg.sac.bc_steps and not seen_obs:
        raise RuntimeError(f"none of the {cfg.sac.demos} demonstrations succeeded: nothing to clone")
    return stats, np.asarray(seen_obs), np.asarray(seen_actions)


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


def write_video(model, cfg: TrainConfig, derived: Derived, run: Path, step: int) -> Path:
    video_venv = make_vec_env(cfg, derived, 1, cfg.seed, **video_env_kwargs(cfg.control))
    frames: list = []
    stats = evaluate(model, video_venv, 1, frames=frames)
    video_venv.close()
    return save_video(frames, run, step, stats["success"])
