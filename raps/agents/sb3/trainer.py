"""SAC and PPO's training loop glue: vector envs, evaluation, checkpoints and videos. The run's
bookkeeping (metrics, TensorBoard, progress, counters, when to evaluate and checkpoint) is the
`RunRecorder`'s; SB3's `learn` runs the algorithm."""

from __future__ import annotations

import pickle
import sys
from pathlib import Path

import numpy as np
import torch
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.logger import configure
from stable_baselines3.common.vec_env import DummyVecEnv, VecFrameStack

from raps.agents.common import (
    RandomStart,
    eval_start_offsets,
    eval_video_name,
    make_env,
    make_recorder,
    save_video,
    summarize,
    video_env_kwargs,
)
from raps.agents.config import Derived, TrainConfig
from raps.agents.sb3.models import algo_class, make_ppo, make_sac, sac_options
from raps.runs import (
    RunRecorder,
    latest_checkpoint,
    read_counters,
    resume_file,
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
            from raps.agents.sb3.her import GoalObservation

            env = GoalObservation(env)
        if training and cfg.start_noise:
            return RandomStart(env, cfg.start_noise, [seed, 11, i], cfg.start_fraction)
        return env

    venv = DummyVecEnv([lambda i=i: build(i) for i in range(n_envs)])
    if cfg.obs == "pixels" and cfg.frame_stack > 1:
        venv = VecFrameStack(venv, cfg.frame_stack)
    return venv


def action_layout(venv) -> dict:
    """The flat action's layout for PrimitiveSAC: `n_primitives` scores, then each primitive's
    `arg_slices` (raw control: none)."""
    codec = venv.get_attr("codec", [0])[0]
    if codec is None:
        return {"n_primitives": 0, "arg_slices": ()}
    return {"n_primitives": codec.num_primitives, "arg_slices": tuple(codec.arg_slices)}


def usage_names(venv, control: str) -> list[str]:
    """The primitives the metrics count; raw control: one column named after the control mode."""
    return [p.name for p in venv.get_attr("primitives", [0])[0]] or [control]


def evaluate(
    model,
    venv,
    episodes: int,
    frames: list | None = None,
    starts: list | None = None,
    seed: int | None = None,
) -> dict:
    """Deterministic-policy episodes on `venv` (one env); episode i starts from the hand offset
    `starts[i]` (`eval_start_offsets`; None: the task's own reset). `seed`: the env is re-seeded before
    the first episode, so that every evaluation (and a resumed run's) draws the same initial states
    where the task randomizes them (robosuite). Returns return/success stats and usage."""
    if seed is not None:
        venv.seed(seed)
    results, completed = [], []
    for i in range(episodes):
        if starts is not None:
            venv.set_options({"start_offset": starts[i]})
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
                frames += venv.env_method("render", indices=0)[0]
        results.append((ret, success, used))
        if "completed_tasks" in infos[0]:
            completed.append(infos[0]["completed_tasks"])
    return summarize(results, completed)


def _innermost(venv):
    while hasattr(venv, "venv"):
        venv = venv.venv
    return venv


def _start_wrappers(venv) -> list[RandomStart]:
    return [e for e in _innermost(venv).envs if isinstance(e, RandomStart)]


class SB3Learner:
    """The recorder's view of an SB3 model: evaluation on `eval_venv`, updates, checkpoint files (model,
    replay buffer, every generator it draws from) and the policy alone for <run>/best."""

    resume_files = ("replay_buffer.pkl",)

    def __init__(self, model, eval_venv, episodes: int, starts: list | None = None, seed: int | None = None):
        self.model, self.eval_venv, self.episodes, self.starts = model, eval_venv, episodes, starts
        self.seed = seed
        self.mid_episode = False
        """Whether some env is inside an episode at this boundary (set by RunCallback): an episode cut
        short (`sim_unstable`) shifts the later ones off the quantum, and a resume starts new episodes."""

    def evaluate(self) -> dict:
        return evaluate(self.model, self.eval_venv, self.episodes, starts=self.starts, seed=self.seed)

    def updates(self) -> int:
        """Gradient steps so far. SB3's PPO counts epochs (`_n_updates` grows by n_epochs per rollout),
        each of which takes one step per minibatch: counted in steps here, as SAC's and Dreamer's are."""
        n = int(getattr(self.model, "_n_updates", 0))
        if hasattr(self.model, "n_epochs") and hasattr(self.model, "n_steps"):
            rollout = self.model.n_steps * self.model.n_envs
            n *= -(-rollout // self.model.batch_size)
        return n

    def save_policy(self, path: Path) -> None:
        self.model.save(path / "model.zip")

    def save_checkpoint(self, path: Path) -> dict:
        model = self.model
        model.save(path / "model.zip")
        if getattr(model, "replay_buffer", None) is not None:
            model.save_replay_buffer(path / "replay_buffer.pkl")
        state = rng_state(model.action_space)
        state["starts"] = [w.state_before_reset for w in _start_wrappers(model.get_env())]
        state["task_rngs"] = model.get_env().get_attr("task_rng_before_reset")
        with open(path / "rng.pkl", "wb") as f:
            pickle.dump(state, f)
        # What resume checks the restored model against (SB3 only warns on an attribute it cannot load),
        # and whether resuming here can equal the uninterrupted run.
        return {"self_imitation_store": len(getattr(model, "successes", ())), "mid_episode": self.mid_episode}


def _restore_rng(ckpt: Path, model, venv) -> None:
    with open(ckpt / "rng.pkl", "rb") as f:
        state = pickle.load(f)
    set_rng_state(state, model.action_space)
    for wrapper, saved in zip(_start_wrappers(venv), state.get("starts", []), strict=False):
        wrapper.rng.bit_generator.state = saved
    for i, saved in enumerate(state.get("task_rngs", [])):
        venv.env_method("restore_task_rng", saved, indices=i)
    # Loading re-seeded the envs (SB3 passes its seed to the next reset), which would draw the first
    # episode's initial state again: the restored generators carry on instead.
    _innermost(venv)._reset_seeds()


class RunCallback(BaseCallback):
    """Reports SB3's steps to the recorder (per-env episode returns, low-level steps, primitive usage)
    and calls its boundaries at episode/rollout boundaries, between updates, so that resume is exact."""

    def __init__(self, recorder: RunRecorder, learner: SB3Learner, quantum: int, n_envs: int):
        super().__init__()
        self.recorder, self.learner, self.quantum = recorder, learner, quantum
        self._ep_return = np.zeros(n_envs)
        self._ep_steps = np.zeros(n_envs, dtype=np.int64)
        self._ep_success = np.zeros(n_envs, dtype=bool)
        self.out_of_time = False

    def _on_training_start(self) -> None:
        self.recorder.start_progress(self.model.num_timesteps)

    def _on_step(self) -> bool:
        infos, rewards, dones = self.locals["infos"], self.locals["rewards"], self.locals["dones"]
        for i, info in enumerate(infos):
            self.recorder.add_steps(int(info["low_level_steps"]), [info["primitive"]])
            self._ep_return[i] += float(rewards[i])
            self._ep_success[i] |= bool(info["success"])
            self._ep_steps[i] = 0 if dones[i] else self._ep_steps[i] + 1
            if dones[i]:
                self.recorder.end_episode(self._ep_return[i], bool(self._ep_success[i]))
                self._ep_return[i], self._ep_success[i] = 0.0, False
        if self.out_of_time:
            return False
        self.recorder.advance_progress(len(infos))
        return True

    def _on_rollout_start(self) -> None:
        # Called after the previous update: the state here is what a resumed run starts from.
        self.boundary(self.model.num_timesteps)

    def _on_training_end(self) -> None:
        self.recorder.close_progress()

    def boundary(self, step: int, final: bool = False) -> None:
        """The recorder's boundary at every multiple of the quantum (whole episodes of every env and
        whole PPO rollouts); the first past the wall-clock budget is the run's last."""
        if step % self.quantum:
            return
        # Never at step 0: a run stops at an episode boundary it reached, with a checkpoint to resume from.
        if not final and step > 0 and self.recorder.out_of_time():
            final = self.out_of_time = True  # wrap up here; the next step tells SB3 to stop
        self.learner.mid_episode = bool(self._ep_steps.any())
        self.recorder.boundary(step, since=step - self.quantum, final=final)
        if self.recorder.interrupted is not None:
            self.out_of_time = True  # stopped by SIGTERM after a checkpoint: the next step ends learn


def spirl_prior_path(cfg: TrainConfig) -> str | None:
    """The SPiRL prior SAC is regularised towards (control="spirl"), else None."""
    if cfg.algo != "sac" or cfg.control != "spirl":
        return None
    path = getattr(cfg, "prior", None)
    if path is None:
        raise ValueError("control='spirl' needs --prior DIR, a directory written by raps prior train")
    return str(path)


def _load_or_build(cfg: TrainConfig, derived: Derived, run: Path, venv):
    """The model a run continues from (its latest complete checkpoint, on resume) or a new one; and
    that checkpoint's counters (None for a new model)."""
    layout = action_layout(venv) if cfg.algo == "sac" else {}
    ckpt = latest_checkpoint(run) if cfg.resume else None
    if ckpt is None:
        if cfg.resume:
            print(f"no complete checkpoint in {run}: starting from scratch")
        if cfg.algo == "sac":
            prior = spirl_prior_path(cfg)
            model = make_sac(
                cfg.sac, venv, cfg.obs, derived.gamma, cfg.seed, derived.device, **layout, prior_path=prior
            )
        else:
            model = make_ppo(cfg.ppo, venv, cfg.obs, derived.gamma, cfg.seed, derived.device)
        return model, None
    # The run's config decides SAC's options, also over a checkpoint saved before the model kept them.
    options = sac_options(cfg.sac, **layout) if cfg.algo == "sac" else {}
    if spirl_prior_path(cfg) is not None:
        options["prior_path"] = spirl_prior_path(cfg)
    algo = algo_class(cfg.algo, cfg.control)
    model = algo.load(ckpt / "model.zip", env=venv, device=derived.device, **options)
    if getattr(model, "replay_buffer", None) is not None:  # SAC: its checkpoints hold the buffer
        model.load_replay_buffer(resume_file(ckpt, "replay_buffer.pkl"))
    counters = read_counters(ckpt)
    _restore_rng(ckpt, model, venv)
    if cfg.algo == "sac":
        saved = counters.get("self_imitation_store", 0)
        if len(model.successes) != saved:
            raise RuntimeError(
                f"{ckpt}: the self-imitation store holds {len(model.successes)} transitions, the "
                f"checkpoint saved {saved}; the model did not load completely"
            )
        model.successes.drop_partial_episodes()  # the envs start new episodes on resume
    print(f"resuming {run} from {ckpt.name}")
    if counters.get("mid_episode"):
        print(
            f"warning: {ckpt.name} fell inside an episode (an earlier one was cut short when the simulation "
            "diverged, sim_unstable); the resumed envs start new episodes, so this run will not equal an "
            "uninterrupted one step for step",
            file=sys.stderr,
        )
    return model, counters


def train_sb3(cfg: TrainConfig, derived: Derived, run: Path) -> None:
    torch.set_num_threads(max(1, torch.get_num_threads()))
    venv = make_vec_env(cfg, derived, derived.n_envs, cfg.seed, training=True)
    eval_venv = make_vec_env(cfg, derived, 1, cfg.seed)
    model, counters = _load_or_build(cfg, derived, run, venv)
    model.set_logger(configure(str(run / "tb"), ["tensorboard"]))
    starts = eval_start_offsets(cfg, cfg.eval_episodes)
    learner = SB3Learner(model, eval_venv, cfg.eval_episodes, starts, seed=cfg.seed)
    names = usage_names(venv, cfg.control)
    recorder = make_recorder(
        cfg,
        run,
        names,
        learner,
        model.logger,
        counters,
        unit=derived.quantum,
        keep_best=True,
    )
    callback = RunCallback(recorder, learner, derived.quantum, derived.n_envs)
    if cfg.algo == "sac" and cfg.sac.demos and counters is None:
        # After the recorder exists, so that the recorded wall-clock includes the demonstrations.
        from raps.agents.sb3.demos import add_demonstrations

        add_demonstrations(model, cfg, make_vec_env(cfg, derived, 1, cfg.seed), run)
    # Whole episodes (and PPO rollouts) only, so that the last checkpoint is an exact resume point.
    total = -(-cfg.total_steps // derived.quantum) * derived.quantum
    remaining = total - model.num_timesteps
    if remaining > 0:
        model.learn(remaining, callback=callback, reset_num_timesteps=False, log_interval=10**9)
    if recorder.interrupted is None:
        callback.boundary(model.num_timesteps, final=True)
        if cfg.video:
            write_video(model, cfg, derived, run, model.num_timesteps)
    venv.close()
    eval_venv.close()
    recorder.raise_if_interrupted()


def write_video(
    model, cfg: TrainConfig, derived: Derived, run: Path, step: int, env_kwargs: dict | None = None, name=None
) -> Path:
    video_venv = make_vec_env(
        cfg, derived, 1, cfg.seed, **(env_kwargs or {}), **video_env_kwargs(cfg.control)
    )
    frames: list = []
    stats = evaluate(model, video_venv, 1, frames=frames, seed=cfg.seed)
    video_venv.close()
    return save_video(frames, run, step, stats["success"], name)


def evaluate_checkpoint(
    cfg: TrainConfig,
    derived: Derived,
    ckpt: Path,
    episodes: int,
    video: bool,
    run: Path,
    env_kwargs: dict,
    step: int,
) -> dict:
    """`raps eval` of a saved policy (`ckpt`: a checkpoint or <run>/best; `step`: its env step), its
    episodes started as the run's evaluations were (`eval_starts`)."""
    venv = make_vec_env(cfg, derived, 1, cfg.seed, **env_kwargs)
    model = algo_class(cfg.algo, cfg.control).load(ckpt / "model.zip", env=venv, device=derived.device)
    stats = evaluate(model, venv, episodes, starts=eval_start_offsets(cfg, episodes), seed=cfg.seed)
    venv.close()
    if video:
        write_video(model, cfg, derived, run, step, env_kwargs, eval_video_name(step, env_kwargs, cfg.seed))
    return stats
