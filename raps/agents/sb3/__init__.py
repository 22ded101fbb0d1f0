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
from raps.agents.sb3.success_store import SuccessStore

#: Checkpoints written before this was a package pickled these classes as `raps.agents.sb3.<name>`
#: (SB3 saves the policy class, its features extractor and the success store by reference): they
#: resolve here, imported on first use so that the package stays torch-free.
_MOVED = {
    "PixelEncoder": "raps.agents.sb3.encoder",
    "DetachedConvActor": "raps.agents.sb3.encoder",
    "EncoderCritic": "raps.agents.sb3.encoder",
    "RADPolicy": "raps.agents.sb3.encoder",
    "PrimitiveSAC": "raps.agents.sb3.sac",
}

__all__ = ["PPOConfig", "SACConfig", "SuccessStore", *_MOVED]


def __getattr__(name: str):
    if name in _MOVED:
        import importlib

        return getattr(importlib.import_module(_MOVED[name]), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
