"""SAC and PPO built from their configs on a vector env."""

from __future__ import annotations

from raps.agents.sb3.config import PPOConfig, SACConfig, replay_capacity
from raps.agents.sb3.encoder import RADPolicy, policy_kwargs
from raps.agents.sb3.options import Her, PrimitiveExploration, SelfImitation
from raps.agents.sb3.sac import PrimitiveSAC


def sac_options(cfg: SACConfig, n_primitives: int = 0, arg_slices: tuple[slice, ...] = ()) -> dict:
    """PrimitiveSAC's options that act while it trains: primitive exploration and self-imitation, over
    the env's action layout (`n_primitives` scores, then each primitive's `arg_slices`; 0 and () for
    raw actions). A resumed run passes them to `PrimitiveSAC.load` as well: the run's config decides,
    also for checkpoints saved before the model kept them."""
    return {
        **PrimitiveExploration.of(cfg).sac_kwargs(),
        **SelfImitation.of(cfg).sac_kwargs(),
        "n_primitives": int(n_primitives),
        "arg_slices": tuple(arg_slices),
    }


def make_sac(
    cfg: SACConfig,
    env,
    obs: str,
    gamma: float,
    seed: int,
    device: str,
    n_primitives: int = 0,
    arg_slices: tuple[slice, ...] = (),
    prior_path: str | None = None,
) -> PrimitiveSAC:
    """PrimitiveSAC; with `prior_path` (control="spirl") PriorSAC, regularised towards that prior."""
    her: dict = {}
    if cfg.her:
        from stable_baselines3 import HerReplayBuffer

        her = {
            "replay_buffer_class": HerReplayBuffer,
            "replay_buffer_kwargs": Her.of(cfg).replay_buffer_kwargs(),
        }
    kwargs = policy_kwargs(obs, cfg.net_arch, shared_encoder=True)
    policy = "MultiInputPolicy" if cfg.her else "MlpPolicy"
    if obs == "pixels":
        policy = RADPolicy
        del kwargs["share_features_extractor"]  # RADPolicy shares the conv layers its own way
    sac_class, prior = PrimitiveSAC, {}
    if prior_path is not None:
        from raps.agents.sb3.prior_sac import PriorSAC

        sac_class = PriorSAC
        prior = {
            "prior_path": str(prior_path),
            "target_divergence": cfg.target_divergence,
            "prior_init_steps": cfg.prior_init_steps,
        }
    return sac_class(
        policy,
        env,
        **her,
        **prior,
        **sac_options(cfg, n_primitives, arg_slices),
        self_imitation_capacity=cfg.self_imitation_capacity,
        critic_warmup=cfg.critic_warmup,
        learning_rate=cfg.learning_rate,
        ent_coef_learning_rate=cfg.ent_coef_learning_rate,
        buffer_size=replay_capacity(cfg, obs),
        learning_starts=cfg.learning_starts,
        batch_size=cfg.batch_size,
        tau=cfg.tau,
        gamma=gamma,
        train_freq=cfg.train_freq,
        gradient_steps=cfg.gradient_steps,
        target_update_interval=cfg.target_update_interval,
        ent_coef=cfg.ent_coef,
        policy_kwargs=kwargs,
        optimize_memory_usage=False,
        seed=seed,
        device=device,
        verbose=0,
    )


def make_ppo(cfg: PPOConfig, env, obs: str, gamma: float, seed: int, device: str):
    from stable_baselines3 import PPO

    rollout = cfg.n_steps * env.num_envs
    if rollout % cfg.n_minibatches:
        raise ValueError(
            f"n_steps * n_envs = {rollout} must be divisible by n_minibatches = {cfg.n_minibatches}"
        )
    return PPO(
        "CnnPolicy" if obs == "pixels" else "MlpPolicy",
        env,
        learning_rate=cfg.learning_rate,
        n_steps=cfg.n_steps,
        batch_size=rollout // cfg.n_minibatches,
        n_epochs=cfg.n_epochs,
        gamma=gamma,
        gae_lambda=cfg.gae_lambda,
        clip_range=cfg.clip_range,
        ent_coef=cfg.ent_coef,
        vf_coef=cfg.vf_coef,
        max_grad_norm=cfg.max_grad_norm,
        policy_kwargs=policy_kwargs(obs, cfg.net_arch, shared_encoder=True),
        seed=seed,
        device=device,
        verbose=0,
    )


def algo_class(algo: str, control: str = ""):
    """The SB3 class a run's model.zip loads with (SAC over a SPiRL prior: PriorSAC)."""
    from stable_baselines3 import PPO

    if algo == "sac" and control == "spirl":
        from raps.agents.sb3.prior_sac import PriorSAC

        return PriorSAC
    return {"sac": PrimitiveSAC, "ppo": PPO}[algo]
