"""The shared tiny training config of the training tests (imported as `tiny_run`: pytest puts tests/ on
sys.path): seconds per run, every algorithm and control."""

import csv

from raps.agents.dreamer.config import DreamerConfig
from raps.agents.sb3.config import PPOConfig, SACConfig
from raps.train import TrainConfig

TASK = "metaworld-drawer-close"


def tiny(run_dir, algo, control, total=40, task=TASK, **kw):
    return TrainConfig(
        task=task,
        algo=algo,
        control=control,
        obs=kw.pop("obs", "state"),
        total_steps=total,
        seed=0,
        run_dir=run_dir,
        device="cpu",
        horizon=kw.pop("horizon", 5 if control == "primitives" else 10),
        log_every=10,
        eval_every=20,
        eval_episodes=1,
        checkpoint_every=20,
        progress=False,
        video=kw.pop("video", False),
        sac=SACConfig(learning_starts=10, batch_size=16, buffer_size=1000, net_arch=(32, 32)),
        ppo=PPOConfig(n_envs=2, n_steps=10, n_minibatches=2, n_epochs=1, net_arch=(32, 32)),
        dreamer=DreamerConfig(
            model_hidden=32,
            deter=16,
            stoch=8,
            rssm_hidden=16,
            batch_size=4,
            batch_length=kw.pop("batch_length", None),
            prefill=10,
            n_envs=2,
        ),
        **kw,
    )


def rows(run):
    with open(run / "metrics.csv") as f:
        return list(csv.DictReader(f))


#: metrics.csv's clock columns, which differ between two runs of one config.
CLOCKS = ("wall_time", "cpu_time", "cpu_share")


def without_wall_clock(metrics: list[dict]) -> list[dict]:
    return [{k: v for k, v in r.items() if k not in CLOCKS} for r in metrics]
