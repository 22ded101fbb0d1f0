"""Record fixed-seed episodes on every control path of the library layer, or compare two recordings bit
for bit: a refactoring of arms / primitives / suites / env must leave them identical.

    python scripts/layer_equivalence_check.py record /tmp/before.npz
    python scripts/layer_equivalence_check.py compare /tmp/before.npz /tmp/after.npz

Each case builds its env, resets it (some with the reset option start_offset, the Kitchen scripted ones
from the scripted tests' seeded start) and steps random or scripted actions; every step records the
observation, reward, terminated/truncated, every info value and the simulator state (qpos, qvel, ctrl,
mocap pose). Only public API is used, so the same script runs before and after a change.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable, Iterator

import numpy as np

import raps

MW, KI, RS = "metaworld-drawer-close", "kitchen-microwave", "robosuite-lift"


def _sim_state(env) -> dict[str, np.ndarray]:
    d = env.unwrapped.task.data
    return {
        "qpos": d.qpos.copy(),
        "qvel": d.qvel.copy(),
        "ctrl": d.ctrl.copy(),
        "mocap_pos": d.mocap_pos.copy(),
        "mocap_quat": d.mocap_quat.copy(),
    }


def _flat(prefix: str, value) -> dict[str, np.ndarray]:
    if isinstance(value, dict):
        out = {}
        for k, v in value.items():
            out.update(_flat(f"{prefix}/{k}", v))
        return out
    if isinstance(value, list):
        value = np.array(value, dtype=str) if value else np.zeros(0, dtype=str)
    return {prefix: np.asarray(value)}


def _random_actions(space, seed: int) -> Iterator[np.ndarray]:
    rng = np.random.default_rng(seed)
    while True:
        yield rng.uniform(-1.0, 1.0, space.shape).astype(np.float32)


def _each_primitive(env, seed: int) -> Iterator[np.ndarray]:
    """Every primitive of the env in turn, with random physical args (twice round)."""
    u, rng = env.unwrapped, np.random.default_rng(seed)
    for _ in range(2):
        for spec in u.primitives:
            yield u.encode_action(spec.name, *rng.uniform(spec.low, spec.high))


def _scripted(task_id: str) -> Callable:
    from raps.scripted import solutions

    return lambda env, seed: solutions()[task_id](env.unwrapped)


def _kitchen_scripted_start(env, seed: int):
    """The Kitchen scripted tests' seeded start, whichever form the library offers."""
    from raps.scripted import kitchen

    if hasattr(kitchen, "perturb_start"):
        obs, info = env.reset(seed=seed)
        kitchen.perturb_start(env.unwrapped, seed)
        return env.unwrapped._observe(), info
    from raps.scripted import start_options

    return env.reset(seed=seed, options=start_options(seed))


#: name -> (task, make kwargs, reset options (or a start function), action source, seed, max steps)
CASES: dict[str, tuple] = {
    "mw-prim-random": (MW, {}, {}, "random", 1, 10),
    "mw-prim-each": (MW, {"horizon": 40}, {}, "each", 2, 40),
    "mw-prim-stoptol": (MW, {"horizon": 40, "stop_tolerance": 0.005}, {}, "each", 3, 40),
    "mw-prim-dense": (MW, {"reward": "dense"}, {}, "random", 4, 5),
    "mw-prim-6dof": (MW, {"dummy": "6dof"}, {}, "random", 5, 10),
    "mw-scripted": (MW, {}, {}, _scripted(MW), 0, 5),
    "mw-start-offset": (MW, {}, {"start_offset": [0.05, -0.04, 0.03]}, "random", 6, 5),
    "mw-start-offset-clipped": (MW, {}, {"start_offset": [0.6, 0.6, -0.6]}, "each", 7, 5),
    "mw-raw": (MW, {"control": "raw"}, {}, "random", 8, 60),
    "mw-vices": (MW, {"control": "vices"}, {}, "random", 9, 25),
    "mw-vices-start-offset": (
        MW,
        {"control": "vices"},
        {"start_offset": [0.03, 0.02, -0.02]},
        "random",
        9,
        10,
    ),
    "mw-dmp": (MW, {"control": "dmp"}, {}, "random", 10, 8),
    "ki-prim-random": (KI, {}, {}, "random", 11, 5),
    "ki-prim-each": (KI, {"horizon": 40}, {}, "each", 12, 24),
    "ki-prim-stoptol": (KI, {"horizon": 40, "stop_tolerance": 0.005}, {}, "each", 13, 24),
    "ki-prim-6dof": (KI, {"dummy": "6dof"}, {}, "random", 14, 5),
    "ki-start-offset": (KI, {}, {"start_offset": [-0.04, 0.05, 0.02]}, "each", 15, 5),
    "ki-raw": (KI, {"control": "raw"}, {}, "random", 16, 30),
    "ki-joint-velocity": (KI, {"control": "joint_velocity"}, {}, "random", 17, 30),
    "ki-vices": (KI, {"control": "vices"}, {}, "random", 18, 15),
    "ki-dmp": (KI, {"control": "dmp"}, {}, "random", 19, 4),
    "ki-scripted-seed0": (KI, {}, _kitchen_scripted_start, _scripted(KI), 0, 5),
    "ki-scripted-seed1": (KI, {}, _kitchen_scripted_start, _scripted(KI), 1, 5),
    "ki-kettle-scripted-seed2": (
        "kitchen-kettle",
        {},
        _kitchen_scripted_start,
        _scripted("kitchen-kettle"),
        2,
        5,
    ),
    "rs-prim-random": (RS, {}, {}, "random", 20, 5),
    "rs-prim-each": (RS, {"horizon": 40}, {}, "each", 21, 20),
    "rs-prim-stoptol": (RS, {"horizon": 40, "stop_tolerance": 0.005}, {}, "each", 22, 20),
    "rs-scripted": (RS, {}, {}, _scripted(RS), 0, 5),
    "rs-start-offset": (RS, {}, {"start_offset": [0.04, -0.05, 0.03]}, "random", 23, 5),
    "rs-start-offset-clipped": (RS, {}, {"start_offset": [0.5, -0.5, 0.5]}, "each", 24, 5),
    "rs-raw": (RS, {"control": "raw"}, {}, "random", 25, 30),
    "rs-vices": (RS, {"control": "vices"}, {}, "random", 26, 10),
    "rs-dmp": (RS, {"control": "dmp"}, {}, "random", 27, 4),
    # Many primitives, so that targets often land on a workspace bound.
    "rs-prim-random-long": (RS, {"horizon": 100}, {}, "random", 28, 40),
    "mw-prim-random-long": (MW, {"horizon": 100}, {}, "random", 29, 40),
    # "starts": that many resets, each with a random start_offset of up to 0.1 m per axis.
    "mw-start-sweep": (MW, {}, {}, "starts", 30, 30),
    "ki-start-sweep": (KI, {}, {}, "starts", 31, 20),
    "rs-start-sweep": (RS, {}, {}, "starts", 32, 20),
}


def _start_sweep(name: str, env, seed: int, resets: int) -> dict[str, np.ndarray]:
    rng, out = np.random.default_rng(seed), {}
    for k in range(resets):
        obs, _ = env.reset(options={"start_offset": rng.uniform(-0.1, 0.1, 3)})
        out.update(_flat(f"{name}/{k:03d}/obs", obs))
        out.update(_flat(f"{name}/{k:03d}/sim", _sim_state(env)))
    return out


def run_case(name: str) -> dict[str, np.ndarray]:
    task, kwargs, start, source, seed, max_steps = CASES[name]
    env = raps.make(task, obs="state", seed=0, **kwargs)
    if callable(start):
        obs, _ = start(env, seed)
    else:
        obs, _ = env.reset(seed=seed, options=start or None)
    out = {**_flat(f"{name}/reset/obs", obs), **_flat(f"{name}/reset/sim", _sim_state(env))}
    if source == "starts":
        out.update(_start_sweep(name, env, seed, max_steps))
        env.close()
        return out
    if source == "random":
        actions = _random_actions(env.action_space, seed)
    elif source == "each":
        actions = _each_primitive(env, seed)
    else:
        actions = source(env, seed)
    for t, action in zip(range(max_steps), actions):
        obs, reward, terminated, truncated, info = env.step(action)
        key = f"{name}/{t:03d}"
        out.update(_flat(f"{key}/action", np.asarray(action)))
        out.update(_flat(f"{key}/obs", obs))
        out.update(_flat(f"{key}/reward", np.float64(reward)))
        out.update(_flat(f"{key}/done", np.array([terminated, truncated])))
        out.update(_flat(f"{key}/info", info))
        out.update(_flat(f"{key}/sim", _sim_state(env)))
        if terminated or truncated:
            obs, _ = env.reset()
            out.update(_flat(f"{key}/next_reset_obs", obs))
    env.close()
    return out


def record(path: str, names: list[str]) -> None:
    out = {}
    for name in names:
        out.update(run_case(name))
        print(f"recorded {name}", flush=True)
    np.savez(path, **out)


def compare(a_path: str, b_path: str) -> int:
    a, b = np.load(a_path), np.load(b_path)
    cases = sorted({k.split("/")[0] for k in (*a.files, *b.files)})
    bad = 0
    for case in cases:
        ka = sorted(k for k in a.files if k.split("/")[0] == case)
        kb = sorted(k for k in b.files if k.split("/")[0] == case)
        if ka != kb:
            print(f"{case}: DIFFERENT KEYS ({len(set(ka) ^ set(kb))} differ)")
            bad += 1
            continue
        diffs = []
        for k in ka:
            x, y = a[k], b[k]
            if x.dtype != y.dtype or x.shape != y.shape or x.tobytes() != y.tobytes():
                diffs.append(k)
        if not diffs:
            print(f"{case}: identical ({len(ka)} arrays)")
            continue
        bad += 1
        first = diffs[0]
        worst = 0.0
        for k in diffs:
            x, y = a[k], b[k]
            if x.dtype.kind == "f" and x.shape == y.shape:
                worst = max(worst, float(np.max(np.abs(x.astype(float) - y.astype(float)))))
        print(f"{case}: {len(diffs)}/{len(ka)} arrays differ; first {first}; max |diff| {worst:.3g}")
    return 1 if bad else 0


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="cmd", required=True)
    rec = sub.add_parser("record")
    rec.add_argument("out")
    rec.add_argument("--cases", default=None, help="comma-separated case names (default: all)")
    cmp = sub.add_parser("compare")
    cmp.add_argument("a")
    cmp.add_argument("b")
    args = parser.parse_args()
    if args.cmd == "record":
        record(args.out, args.cases.split(",") if args.cases else list(CASES))
        return 0
    return compare(args.a, args.b)


if __name__ == "__main__":
    sys.exit(main())
