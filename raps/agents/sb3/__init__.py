"""SAC and PPO on Stable-Baselines3, over the flat primitive Box (or raw actions).

- `config`: SACConfig, PPOConfig (torch-free); `options`: SAC's feature groups (HER, demonstrations,
  self-imitation, primitive exploration, exploring starts) and the table of what each supports
- `encoder`: the RAD/CURL pixel encoder and SAC's encoder sharing (`RADPolicy`)
- `sac`: `PrimitiveSAC`; `success_store`: the successful episodes self-imitation replays;
  `her`: the goal-dict env HER relabels; `models`: SAC / PPO built from their configs
- `trainer`: the training loop glue (envs, evaluation, checkpoints); `demos`: demonstrations and
  behaviour cloning

Importing this package imports the configs only (no torch); the rest is imported from its module.
"""

from raps.agents.sb3.config import PPOConfig, SACConfig

__all__ = ["PPOConfig", "SACConfig"]
