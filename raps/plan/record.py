"""`raps plan`'s result as data: the found action sequence checked from a fresh reset, decoded into
primitives and physical arguments, written as JSON (`--save`) and replayed (`raps replay`).

The JSON file (format "raps-plan/1") holds what rebuilds the episode (task, suite, the env's options,
the task seed that fixes the placement, the reset's options), the flat actions (float64, written so
they read back bit for bit), the decoded steps, success (from the fresh replay, under the sparse
reward), the planning cost, the planner's settings, the raps version and commit, and a SHA-256 of the
physics state at the end of the replay: a later replay on the same software compares it.
"""

from __future__ import annotations

import json
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from raps import machine
from raps.plan import snapshot
from raps.plan.rollouts import EnvSpec, ranking
from raps.plan.search import PlannerConfig, search

FORMAT = "raps-plan/1"


@dataclass
class Replay:
    """One episode of a plan's actions from a fresh reset."""

    success: bool
    #: Per step: primitive, its named physical args, and the step's success.
    steps: list[dict]
    #: SHA-256 of the physics state after the last step (`raps.plan.snapshot.physics_digest`).
    final_physics_sha256: str
    frames: list | None = None


def decode_steps(env, actions: np.ndarray) -> list[dict]:
    """Each flat action as its primitive and named physical arguments."""
    u = env.unwrapped
    out = []
    for a in actions:
        name, args = u.decode_action(a)
        spec = u.primitives[u.codec.index(name)]
        out.append({"primitive": name, "args": {k: float(v) for k, v in zip(spec.arg_names, args)}})
    return out


def run_actions(spec: EnvSpec, actions: np.ndarray, video_size: int | None = None) -> Replay:
    """Build a fresh env (sparse reward), reset it with the plan's seed and options, and step the actions;
    stops at the first step that succeeds or ends the episode. `video_size`: also record frames."""
    kwargs = {}
    if video_size is not None:
        kwargs = {"render_mode": "rgb_array_list", "render_size": video_size, "record_every": 10}
    env = spec.make(reward="sparse", **kwargs)
    try:
        env.reset(seed=spec.task_seed, options=spec.reset_options())
        frames = env.render() if video_size is not None else None
        steps, success = decode_steps(env, actions), False
        for step, a in zip(steps, actions):
            _, _, terminated, truncated, info = env.step(a)
            if frames is not None:
                frames += env.render()
            step["success"] = bool(info["success"])
            success = success or step["success"]
            if success or terminated or truncated:
                break
        steps = [s for s in steps if "success" in s]
        return Replay(success, steps, snapshot.physics_digest(env.unwrapped), frames)
    finally:
        env.close()


def plan(spec: EnvSpec, cfg: PlannerConfig) -> dict:
    """Plan, check the result from a fresh reset, and return the plan file's contents (a dict)."""
    import raps

    rank = ranking(spec.task)  # before any env is built: a task the planner cannot rank fails here
    t0 = time.perf_counter()
    found = search(spec, cfg)
    checked = run_actions(spec, found.actions)
    return {
        "format": FORMAT,
        "task": spec.task,
        "suite": spec.task.split("-", 1)[0],
        "task_seed": spec.task_seed,
        "env": {
            "control": "primitives",
            "obs": "state",
            "reward": "sparse",
            "horizon": spec.horizon,
            "robot": spec.robot,
        },
        "reset": {"seed": spec.task_seed, "options": spec.reset_options()},
        "actions": [[float(v) for v in a] for a in found.actions],
        "steps": checked.steps,
        "success": checked.success,
        "found_in_search": found.solved_in_search,
        "cost": {
            "rollouts": found.rollouts,
            "first_success_rollout": found.first_success,
            "primitive_steps": found.primitive_steps,
            "seconds": round(found.seconds, 3),
            "seconds_with_check": round(time.perf_counter() - t0, 3),
        },
        "planner": {**asdict(cfg), "algorithm": "cem", "ranked_by": rank},
        "final_physics_sha256": checked.final_physics_sha256,
        "raps_version": raps.__version__,
        "commit": machine.source_commit(),
    }


def spec_of(data: dict) -> EnvSpec:
    """The env spec a plan file's contents describe (checked)."""
    if not isinstance(data, dict) or data.get("format") != FORMAT:
        got = data.get("format") if isinstance(data, dict) else type(data).__name__
        raise ValueError(f"not a raps plan file: format {got!r}, expected {FORMAT!r}")
    offset = data.get("reset", {}).get("options", {}).get("start_offset")
    env = data.get("env", {})
    return EnvSpec(
        task=data["task"],
        task_seed=int(data["task_seed"]),
        horizon=env.get("horizon"),
        robot=env.get("robot"),
        start_offset=None if offset is None else tuple(float(v) for v in offset),
    )


def load(path: str | Path) -> dict:
    path = Path(path)
    if not path.is_file():
        raise ValueError(f"plan file {str(path)!r} does not exist")
    try:
        data = json.loads(path.read_text())
    except json.JSONDecodeError as e:
        raise ValueError(f"plan file {str(path)!r} is not JSON: {e}") from None
    spec_of(data)
    return data


def plans_for(
    directory: str | Path, task: str, task_seed: int, max_steps: int | None = None, robot: str | None = None
) -> list[dict]:
    """The successful plans in `directory` (its raps plan files; other JSON files are passed over) for
    `task` at placement `task_seed` on `robot` (None: the suite's arm), from the task's own reset (no
    start offset), of at most `max_steps` decisions, in file-name order: what replays as a
    demonstration in a training env of that placement and arm."""
    found = []
    for path in sorted(Path(directory).glob("*.json")):
        try:
            data = load(path)
        except ValueError:
            continue
        spec, env = spec_of(data), data.get("env", {})
        if (spec.task, spec.task_seed, spec.robot) != (task, task_seed, robot) or not data.get("success"):
            continue
        if spec.start_offset is not None or env.get("control") != "primitives":
            continue
        if max_steps is None or len(data["actions"]) <= max_steps:
            found.append({**data, "file": path.name})
    return found


def save(data: dict, path: str | Path) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(data, indent=1) + "\n")
    return path


def replay(data: dict, video: str | Path | None = None, video_size: int = 256) -> Replay:
    """Replay a plan file's actions from a fresh reset (and write an mp4 to `video`)."""
    actions = np.asarray(data["actions"], dtype=np.float64).reshape(len(data["actions"]), -1)
    result = run_actions(spec_of(data), actions, video_size if video is not None else None)
    if video is not None:
        import imageio.v2 as imageio

        Path(video).parent.mkdir(parents=True, exist_ok=True)
        imageio.mimwrite(video, result.frames, fps=30, macro_block_size=16)
    return result


def describe(data: dict) -> str:
    """The plan as text: one line per step, then success and cost."""
    cost = data["cost"]
    method = data["planner"]["method"]
    head = (
        f"{data['task']} (task seed {data['task_seed']}): "
        f"{'solved' if data['success'] else 'not solved'} with {len(data['steps'])} primitives; "
        f"planning cost {cost['rollouts']} rollouts ({cost['primitive_steps']} primitive steps), "
        f"{cost['seconds']:.1f} s ({method} CEM, seed {data['planner']['seed']})"
    )
    lines = [head]
    for i, step in enumerate(data["steps"]):
        args = " ".join(f"{k}={v:+.3f}" for k, v in step["args"].items())
        lines.append(f"  {i + 1}. {step['primitive']:<20s} {args}{'  -> success' if step['success'] else ''}")
    return "\n".join(lines)
