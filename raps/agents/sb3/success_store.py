"""The transitions of SAC's own successful training episodes, which self-imitation replays."""

from __future__ import annotations

import numpy as np


class SuccessStore:
    """The transitions of successful training episodes, up to each one's first success: a ring of
    `capacity` (observation, action, relevant-entry mask) triples. It samples with its own generator,
    which is saved with the model, so a resumed run draws the same batches."""

    def __init__(self, capacity: int, seed: int = 0):
        if capacity < 1:
            raise ValueError(f"self_imitation_capacity must be a positive integer, got {capacity!r}")
        self.capacity = capacity
        self.rng = np.random.default_rng([seed, 23])
        self.obs = self.actions = self.masks = None
        self.size = self.next = 0
        self.episodes = 0
        self._pending: dict[int, list] = {}  # env index -> this episode's (obs, action, mask) so far
        self._succeeded: set[int] = set()  # envs whose current episode has succeeded

    def __len__(self) -> int:
        return self.size

    def record(self, obs, actions, dones, infos, relevant_dims) -> None:
        """One vector-env step: `obs` the observations the `actions` were taken in."""
        if isinstance(obs, dict):
            raise ValueError("self-imitation takes flat state observations, not dict observations")
        for i in range(len(dones)):
            if i not in self._succeeded:
                self._pending.setdefault(i, []).append(
                    (np.array(obs[i]), np.array(actions[i]), relevant_dims(actions[i]))
                )
                if infos[i].get("success"):
                    self._succeeded.add(i)
            if dones[i]:
                self.finish(i)

    def drop_partial_episodes(self) -> None:
        """Forget the episodes in progress (their envs are reset, as on resume)."""
        self._pending.clear()
        self._succeeded.clear()

    def finish(self, i: int = 0) -> None:
        """End env `i`'s episode (done, or cut short by its caller): keep it if it succeeded."""
        if i in self._succeeded:
            self._add(self._pending.get(i, []))
            self.episodes += 1
        self._pending.pop(i, None)
        self._succeeded.discard(i)

    def _add(self, transitions: list) -> None:
        for obs, action, mask in transitions:
            if self.obs is None:
                self.obs = np.zeros((self.capacity, *obs.shape), dtype=np.float32)
                self.actions = np.zeros((self.capacity, *action.shape), dtype=np.float32)
                self.masks = np.zeros((self.capacity, *action.shape), dtype=np.float32)
            self.obs[self.next], self.actions[self.next], self.masks[self.next] = obs, action, mask
            self.next = (self.next + 1) % self.capacity
            self.size = min(self.size + 1, self.capacity)

    def sample(self, batch_size: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        idx = self.rng.integers(0, self.size, size=batch_size)
        return self.obs[idx], self.actions[idx], self.masks[idx]
