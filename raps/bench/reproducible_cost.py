"""What the reproducible-kernels mode (`raps.machine`) costs: ms per SAC gradient step and per Dreamer
update with the mode on vs off, on this machine.

The mode's environment is read once when torch loads, so each side runs in its own fresh interpreter (a
worker, `python -m raps.bench.reproducible_cost --worker`): "on" with `raps.machine.mode_environment()`
and `enter_mode` (one thread, deterministic algorithms), "off, 1 thread" without the kernel pins but
with the same one thread (the mode's kernels against the machine's own, thread for thread), and "off,
default threads" without any of it (what `raps train --no-reproducible` runs by hand), and "on,
MKL_CBWR=COMPATIBLE", the mode with MKL's one branch promised equal across CPU vendors (set by hand
before `raps train`: what exactness between AMD and Intel machines would cost). The workers are
started together, build their learners and warm up, then time blocks of updates in turn, A/B/C/D then
D/C/B/A, so that a shared CPU's load drifts onto every side alike; min and median over the blocks of the
time per update. A block runs whole chunks (`Sizes.sac_chunk` SAC gradient steps, one Dreamer update)
until its seconds are up, so that a slow side (two threads on a loaded machine) costs seconds, not
minutes.

Sizes are the experiment files' cpu scale: SAC from Meta-World's state observations over primitives
(metaworld-six's cpu scale: `SACConfig`'s batch of 512 and 256x256 networks), Dreamer from state over
primitives (kitchen-pilot's cpu scale: `DreamerConfig`'s defaults, batches of 2500 / H whole episodes,
500 x 6 for Meta-World's H = 5). This module imports no torch; its workers do.
"""

from __future__ import annotations

import dataclasses
import json
import os
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field

from raps.bench.common import append_report, median

TASK = "metaworld-drawer-close"
#: The lines a worker answers with start with this (anything else on its stdout is some library's).
REPLY = "@@reproducible-cost "
#: Seconds between timed blocks (a multi-threaded side's OpenMP threads keep spinning for a while).
PAUSE_S = 0.3


@dataclass(frozen=True)
class Sizes:
    """What one worker builds and times (defaults: the cpu scale's)."""

    sac_batch: int = 512
    sac_net: tuple[int, ...] = (256, 256)
    sac_buffer: int = 20_000
    """Random transitions in the replay buffer the batches are drawn from."""
    sac_chunk: int = 10
    """SAC gradient steps per `train` call (a block runs whole chunks)."""
    dreamer: dict = field(default_factory=dict)
    """DreamerConfig fields other than its defaults (e.g. tiny sizes for a test)."""


#: Sides: (name, whether the mode is on, threads: 1, or None for torch's default, MKL's CNR branch set
#: by hand before the mode: None for the mode's own). "on, COMPATIBLE" is the mode with the one MKL
#: branch promised equal across CPU vendors (the mode keeps a branch the user set).
SIDES = (
    ("on", True, 1, None),
    ("off, 1 thread", False, 1, None),
    ("off, default threads", False, None, None),
    ("on, MKL_CBWR=COMPATIBLE", True, 1, "COMPATIBLE"),
)


def side_environment(
    mode: bool, threads: int | None, base: dict | None = None, mkl_branch: str | None = None
) -> dict:
    """A worker's environment: the mode's (`mode_environment`, with MKL's branch `mkl_branch` where
    given), or `base` without any of the mode's variables, with OMP/MKL_NUM_THREADS = `threads` where
    given."""
    from raps.machine import PINNED, mode_environment

    env = dict(os.environ if base is None else base)
    for key in PINNED:
        env.pop(key, None)
    if mode:
        if mkl_branch is not None:
            env["MKL_CBWR"] = mkl_branch
        return mode_environment(env)
    if threads is not None:
        env["OMP_NUM_THREADS"] = env["MKL_NUM_THREADS"] = str(threads)
    return env


# ---- the worker (its own interpreter) ---------------------------------------------------------------


class _Worker:
    """Builds SAC and Dreamer at `sizes` on random data, and times blocks of their updates."""

    def __init__(self, mode: bool, sizes: Sizes):
        from raps import machine

        status = machine.pin_environment(mode)  # the parent set the environment: this only checks it
        import numpy as np
        import torch

        self.status = machine.enter_mode(status)
        import raps

        torch.manual_seed(0)
        env = raps.make(TASK, obs="state", control="primitives")
        self._build_sac(env, sizes, np.random.default_rng(0))
        self._build_dreamer(env, sizes)
        env.close()

    def _build_sac(self, env, sizes: Sizes, rng) -> None:
        from stable_baselines3.common.logger import Logger

        from raps.agents.sb3.config import SACConfig
        from raps.agents.sb3.models import make_sac

        codec = env.unwrapped.codec
        cfg = SACConfig(batch_size=sizes.sac_batch, net_arch=sizes.sac_net, buffer_size=sizes.sac_buffer)
        # gamma 1 - 1/H over Meta-World's 5 primitives (what it is does not change the work).
        model = make_sac(cfg, env, "state", 0.8, 0, "cpu", codec.num_primitives, tuple(codec.arg_slices))
        # A logger with no outputs: SB3's configure(None) would make a stray dated folder in the temp dir.
        model.set_logger(Logger(folder=None, output_formats=[]))
        buf = model.replay_buffer
        n = sizes.sac_buffer
        buf.observations[:n] = rng.normal(size=buf.observations[:n].shape).astype(buf.observations.dtype)
        buf.next_observations[:n] = rng.normal(size=buf.next_observations[:n].shape)
        buf.actions[:n] = rng.uniform(-1, 1, size=buf.actions[:n].shape)
        buf.rewards[:n] = rng.uniform(0, 1, size=buf.rewards[:n].shape)
        buf.pos, buf.full = 0, True
        self.sac, self.sac_batch, self.sac_chunk = model, sizes.sac_batch, sizes.sac_chunk
        self.sac_shape = f"obs {env.observation_space.shape[0]}, action {env.action_space.shape[0]}"

    def _build_dreamer(self, env, sizes: Sizes) -> None:
        from raps.agents.dreamer.agent import Dreamer, DreamerConfig
        from raps.bench.dreamer_throughput import PRIMITIVE_HORIZON, _batch

        cfg, codec = DreamerConfig(**sizes.dreamer), env.unwrapped.codec
        obs_dim, a_dim = env.observation_space.shape[0], env.action_space.shape[0]
        prims = (codec.num_primitives, codec.arg_slices)
        h = PRIMITIVE_HORIZON
        self.dreamer = Dreamer(cfg, "state", obs_dim, a_dim, prims, 1 - 1 / h, h, "cpu", 0)
        b, t = cfg.batch_shape(True, h)
        self.dreamer_batch = _batch("state", b, t, self.dreamer._action_dim(), obs_dim)
        self.dreamer_shape = f"{b} x {t}, hidden {cfg.model_hidden}, deter {cfg.deter}, stoch {cfg.stoch}"

    def block(self, what: str, seconds: float) -> tuple[float, int]:
        """(seconds per update, updates) of whole chunks of `what` ("sac": `sac_chunk` gradient steps;
        "dreamer": one update) run until `seconds` have passed (at least one chunk)."""
        n, t0 = 0, time.perf_counter()
        while True:
            if what == "sac":
                self.sac.train(gradient_steps=self.sac_chunk, batch_size=self.sac_batch)
                n += self.sac_chunk
            else:
                self.dreamer.train_step(self.dreamer_batch)
                n += 1
            elapsed = time.perf_counter() - t0
            if elapsed >= seconds:
                return elapsed / n, n

    def describe(self) -> dict:
        from raps.machine import torch_record

        t = torch_record()
        return {
            "requested": self.status["requested"],
            "in_effect": self.status["in_effect"],
            "reason": self.status["reason"],
            **{k: t[k] for k in ("cpu_capability", "mkl_branch", "threads", "deterministic", "torch")},
            "sac": self.sac_shape,
            "dreamer": self.dreamer_shape,
        }


def _reply(obj) -> None:
    print(REPLY + json.dumps(obj), flush=True)


def worker_main(mode: bool, sizes: Sizes, block_seconds: float) -> None:
    """Build, warm up (one chunk each), say ready with what this process runs; then answer each line
    "sac" / "dreamer" on stdin with one block's seconds per update and updates, until "quit" or EOF."""
    w = _Worker(mode, sizes)
    for what in ("sac", "dreamer"):
        w.block(what, 0.0)
    _reply({"ready": w.describe()})
    for line in sys.stdin:
        what = line.strip()
        if what not in ("sac", "dreamer"):
            break
        per_update, n = w.block(what, block_seconds)
        _reply({"s": per_update, "n": n})


# ---- the parent -------------------------------------------------------------------------------------


class _Side:
    def __init__(self, name: str, mode: bool, threads: int | None, mkl_branch: str | None, args: list[str]):
        self.name, self.mode, self.threads = name, mode, threads
        self.log = tempfile.TemporaryFile("w+")
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "raps.bench.reproducible_cost", "--worker", *args, "--mode", str(mode)],
            env=side_environment(mode, threads, mkl_branch=mkl_branch),
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            stderr=self.log,
            text=True,
        )
        self.times: dict[str, list[float]] = {"sac": [], "dreamer": []}
        self.counts: dict[str, int] = {"sac": 0, "dreamer": 0}
        self.info: dict = {}

    def read(self) -> dict:
        for line in self.proc.stdout:
            if line.startswith(REPLY):
                return json.loads(line[len(REPLY) :])
        self.proc.wait()
        self.log.seek(0)
        tail = self.log.read()[-3000:]
        raise RuntimeError(f"worker '{self.name}' exited with {self.proc.returncode}:\n{tail}")

    def ask(self, what: str) -> float:
        self.proc.stdin.write(what + "\n")
        self.proc.stdin.flush()
        reply = self.read()
        self.times[what].append(reply["s"])
        self.counts[what] += reply["n"]
        return reply["s"]

    def close(self) -> None:
        if self.proc.poll() is None:
            try:
                self.proc.stdin.write("quit\n")
                self.proc.stdin.close()
            except OSError:
                pass
            try:
                self.proc.wait(timeout=30)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
        self.log.close()


def _ms(xs: list[float]) -> tuple[float, float]:
    return 1e3 * min(xs), 1e3 * median(xs)


def table(results: dict) -> list[str]:
    """The report's table: per update kind, each side's min / median ms, the mode's ratio (on / off)
    of medians (and of minima) against both off sides, and what MKL's COMPATIBLE branch costs on top
    of the mode (COMPATIBLE / on)."""
    names = [side[0] for side in SIDES]
    on, off1, offd, compatible = names
    head = " | ".join(f"{n}: min / median ms" for n in names)
    lines = [
        f"| update | {head} | on / off, 1 thread (median; min) | on / off, default threads (median; min) "
        "| COMPATIBLE / on (median; min) |",
        "|---|" + "---|" * (len(names) + 3),
    ]
    label = {"sac": "SAC gradient step", "dreamer": "Dreamer update"}
    for what in ("sac", "dreamer"):
        r = results[what]
        cells = " | ".join("{:.2f} / {:.2f}".format(*r[n]) for n in names)
        pairs = ((on, off1), (on, offd), (compatible, on))
        ratios = [f"**{r[a][1] / r[b][1]:.3f}**; {r[a][0] / r[b][0]:.3f}" for a, b in pairs]
        lines.append(f"| {label[what]} | {cells} | {' | '.join(ratios)} |")
    return lines


def run(
    repeats: int = 5,
    block_seconds: float = 2.0,
    sizes: Sizes | None = None,
    write: bool = True,
) -> dict:
    """Time `repeats` blocks of about `block_seconds` of SAC gradient steps and of Dreamer updates on
    every side (`SIDES`), interleaved. Returns {"sac": {side: (min ms, median ms)}, "dreamer": ...,
    "updates": {side: {"sac": steps timed, "dreamer": updates timed}}, "sides": {side: what its process
    ran}, "seconds": wall-clock of the whole benchmark}."""
    sizes = sizes or Sizes()
    args = ["--sizes", json.dumps(dataclasses.asdict(sizes)), "--block-seconds", repr(float(block_seconds))]
    t0 = time.perf_counter()
    sides = [_Side(name, mode, threads, branch, args) for name, mode, threads, branch in SIDES]
    try:
        for side in sides:
            side.info = side.read()["ready"]
        for r in range(repeats):
            for side in sides if r % 2 == 0 else sides[::-1]:
                for what in ("sac", "dreamer"):
                    side.ask(what)
                    # OpenMP's threads spin a while after their work: let them go idle before the next.
                    time.sleep(PAUSE_S)
    finally:
        for side in sides:
            side.close()
    results = {what: {s.name: _ms(s.times[what]) for s in sides} for what in ("sac", "dreamer")} | {
        "updates": {s.name: dict(s.counts) for s in sides},
        "sides": {s.name: s.info for s in sides},
        "seconds": time.perf_counter() - t0,
    }
    if write:
        lines = table(results)
        first = results["sides"][SIDES[0][0]]
        lines.append(
            f"- SAC (SB3's `train`, Meta-World state over primitives): {first['sac']}, batch "
            f"{sizes.sac_batch}, net {'x'.join(map(str, sizes.sac_net))}; Dreamer from state over "
            f"primitives (world model + behaviour): batch {first['dreamer']}"
        )
        lines.append(
            f"- {repeats} blocks of >= {block_seconds:g} s per side and update kind (whole chunks of "
            f"{sizes.sac_chunk} SAC steps or 1 Dreamer update), interleaved (A/B/C/D, D/C/B/A, ...), each "
            f"side in its own fresh process after a warm-up chunk; took {results['seconds']:.0f} s"
        )
        for name, info in results["sides"].items():
            mode = (
                "mode in effect"
                if info["in_effect"]
                else f"mode requested, not in effect: {info['reason']}"
                if info["requested"]
                else "mode off"
            )
            n = results["updates"][name]
            lines.append(
                f"- {name}: torch {info['torch']}, kernels {info['cpu_capability']}, MKL branch "
                f"{info['mkl_branch']}, {info['threads']} thread(s), deterministic algorithms "
                f"{'on' if info['deterministic'] else 'off'}; {mode}; timed {n['sac']} SAC steps, "
                f"{n['dreamer']} Dreamer updates"
            )
        given = {"repeats": repeats, "block-seconds": block_seconds}
        defaults = {"repeats": 5, "block-seconds": 2.0}
        cmd = "raps bench reproducible-cost" + "".join(
            f" --{k} {v:g}" for k, v in given.items() if v != defaults[k]
        )
        append_report("Reproducible-kernels mode: cost per update (on vs off)", cmd, lines)
    return results


def _worker_cli(argv: list[str]) -> None:
    import argparse

    p = argparse.ArgumentParser(prog="python -m raps.bench.reproducible_cost")
    p.add_argument("--worker", action="store_true", required=True)
    p.add_argument("--mode", choices=("True", "False"), required=True)
    p.add_argument("--sizes", required=True)
    p.add_argument("--block-seconds", type=float, required=True)
    a = p.parse_args(argv)
    given = json.loads(a.sizes)
    sizes = Sizes(**{**given, "sac_net": tuple(given["sac_net"])})
    worker_main(a.mode == "True", sizes, a.block_seconds)


if __name__ == "__main__":
    _worker_cli(sys.argv[1:])
