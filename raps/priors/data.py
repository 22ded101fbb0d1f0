"""The offline data a prior learns from: a raw-layout dataset written by `raps data collect` (Minari's
format), read into per-episode arrays, split into training and held-out episodes, and the state
normalisation statistics (computed on the training episodes, stored with the model).

Only the raw layout is a prior's data: one row per raw control period, the raw action that reproduces
the motion (a primitive-layout dataset is refused, naming its raw twin where it has one). Minari's rows:
`observations` has one row more than `actions` (the reset observation first); step t pairs
observation t with action t. Pixel datasets (a Dict of pixels and state) give their state.

Imports numpy and minari (not torch).
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

#: Standard deviations below this are raised to it (joints the data never moves must not blow up the
#: normalised state when they do move), and normalised states are clipped to +-`NORMALISED_CLIP`.
MIN_STD = 1e-2
NORMALISED_CLIP = 10.0

#: The successful-episode rule, as recorded in prior.json.
SUCCESS_RULE = (
    "an episode is successful when its sparse reward is ever > 0, i.e. it completed at least one of its "
    "target subtasks (Kitchen chains count the subtasks they finished; single tasks their success)"
)


@dataclass(frozen=True)
class EpisodeArrays:
    """One episode: states (T + 1, state_dim; the reset first), actions (T, action_dim), rewards (T,)."""

    index: int
    seed: int
    states: np.ndarray
    actions: np.ndarray
    rewards: np.ndarray
    targets: tuple[str, ...] = ()
    completed: tuple[str, ...] = ()

    @property
    def successful(self) -> bool:
        """See `SUCCESS_RULE`."""
        return bool(np.any(self.rewards > 0))

    @property
    def subtasks_done(self) -> int:
        return int(np.sum(self.rewards))


@dataclass(frozen=True)
class PriorDataset:
    """A raw-layout dataset's episodes and its raps metadata (task, suite, control, source, seeds)."""

    dataset_id: str
    metadata: dict
    episodes: list[EpisodeArrays] = field(repr=False)
    #: The datasets directory it was read from (MINARI_DATASETS_PATH then; None: minari's default).
    data_path: str | None = None

    @property
    def state_dim(self) -> int:
        return int(self.episodes[0].states.shape[1])

    @property
    def action_dim(self) -> int:
        return int(self.episodes[0].actions.shape[1])

    @property
    def suite(self) -> str:
        return str(self.metadata["suite"])

    def record(self) -> dict:
        """The dataset's entry in prior.json."""
        return {
            "id": self.dataset_id,
            "data_path": self.data_path,
            "metadata": self.metadata,
            "episodes": len(self.episodes),
        }


def _minari():
    try:
        import minari
    except ImportError:
        raise ValueError(
            'priors read datasets with minari: pip install "raps-rl[data]" (or "minari[arrow]>=0.5,<0.6")'
        ) from None
    return minari


def load_dataset(dataset_id: str, data_path: Path | None = None) -> PriorDataset:
    """Read a raw-layout dataset written by `raps data collect` (from `data_path`, else
    MINARI_DATASETS_PATH, else minari's default directory)."""
    minari = _minari()
    if data_path is not None:
        if not Path(data_path).is_dir():
            raise ValueError(f"--data-path {str(data_path)!r} is not a directory")
        os.environ["MINARI_DATASETS_PATH"] = str(Path(data_path).resolve())
    local = sorted(minari.list_local_datasets())
    if dataset_id not in local:
        raise ValueError(f"dataset {dataset_id!r} not found; local datasets: {local}")
    ds = minari.load_dataset(dataset_id)
    raw = ds.storage.metadata.get("raps")
    if raw is None:
        raise ValueError(f"dataset {dataset_id!r} was not written by raps data collect (no raps metadata)")
    meta = json.loads(raw)
    if meta.get("layout") != "raw":
        twin = meta.get("layouts", {}).get("raw")
        hint = f"; its raw twin is {twin!r}" if twin else " (collect with --layout raw or both)"
        raise ValueError(
            f"dataset {dataset_id!r} has the {meta.get('layout')!r} layout; a prior learns from raw "
            f"actions, the raw layout{hint}"
        )
    episodes_meta = list(ds.storage.get_episode_metadata(ds.episode_indices))
    episodes = []
    for episode, em in zip(ds.iterate_episodes(), episodes_meta):
        obs = episode.observations
        states = obs["state"] if isinstance(obs, dict) else obs
        options = em.get("options", {})
        episodes.append(
            EpisodeArrays(
                index=int(episode.id),
                seed=int(em.get("seed", -1)),
                states=np.asarray(states, dtype=np.float32),
                actions=np.asarray(episode.actions, dtype=np.float32),
                rewards=np.asarray(episode.rewards, dtype=np.float64),
                targets=tuple(options.get("targets", ())),
                completed=tuple(options.get("raw_completed", ())),
            )
        )
    if not episodes:
        raise ValueError(f"dataset {dataset_id!r} has no episodes")
    return PriorDataset(dataset_id, meta, episodes, os.environ.get("MINARI_DATASETS_PATH"))


def split_episodes(n: int, held_out: float, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """(training, held-out) episode indices of `n` episodes: a seeded permutation, the held-out share
    rounded, at least one episode each side."""
    if n < 2:
        raise ValueError(f"a held-out split needs at least 2 episodes, got {n}")
    if not 0.0 < held_out < 1.0:
        raise ValueError(f"held_out must be a share in (0, 1), got {held_out}")
    order = np.random.default_rng([seed, 2029]).permutation(n)
    k = min(n - 1, max(1, round(held_out * n)))
    return np.sort(order[k:]), np.sort(order[:k])


@dataclass(frozen=True)
class Normaliser:
    """State normalisation: (s - mean) / std, std floored at `MIN_STD`, clipped to +-`NORMALISED_CLIP`."""

    mean: np.ndarray
    std: np.ndarray

    @classmethod
    def fit(cls, states: np.ndarray) -> Normaliser:
        states = np.asarray(states, dtype=np.float64)
        return cls(
            states.mean(axis=0).astype(np.float32),
            np.maximum(states.std(axis=0), MIN_STD).astype(np.float32),
        )

    def __call__(self, states: np.ndarray) -> np.ndarray:
        z = (np.asarray(states, dtype=np.float32) - self.mean) / self.std
        return np.clip(z, -NORMALISED_CLIP, NORMALISED_CLIP).astype(np.float32)


def idle_rows(actions: np.ndarray, threshold: float) -> np.ndarray:
    """Which rows of an episode's raw actions (T, A) command nothing: every entry but the last (the
    motion: end-effector deltas) within +-`threshold` and the last (the gripper command, an absolute
    level in every suite) the same as the row before (the first row: never idle). The raw layout waits
    like this while a phase settles."""
    a = np.asarray(actions, dtype=np.float64)
    still = np.all(np.abs(a[:, :-1]) <= threshold, axis=1)
    same_grip = np.r_[False, np.isclose(a[1:, -1], a[:-1, -1])]
    return still & same_grip


def pairs(
    episodes: list[EpisodeArrays], idle_threshold: float | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """(states, actions) of every step of `episodes`: state t with the action taken in it; with
    `idle_threshold`, without the idle rows (`idle_rows`)."""
    if not episodes:
        return np.zeros((0, 0), np.float32), np.zeros((0, 0), np.float32)
    states, actions = [], []
    for e in episodes:
        keep = (
            np.ones(len(e.actions), bool) if idle_threshold is None else ~idle_rows(e.actions, idle_threshold)
        )
        states.append(e.states[: len(e.actions)][keep])
        actions.append(e.actions[keep])
    return np.concatenate(states).astype(np.float32), np.concatenate(actions).astype(np.float32)


__all__ = [
    "MIN_STD",
    "NORMALISED_CLIP",
    "SUCCESS_RULE",
    "EpisodeArrays",
    "Normaliser",
    "PriorDataset",
    "idle_rows",
    "load_dataset",
    "pairs",
    "split_episodes",
]
