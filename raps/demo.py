"""`raps demo`: a short SAC run over primitives (learning curve + eval video), then scripted primitive
solutions of the paper's six Meta-World tasks, the nine Kitchen tasks and robosuite Lift (two arms) and
Door, on the CPU (each suite only when it is installed).

Writes, under the output directory: `sac-run/` and `learning_curve.png`, one mp4 per scripted task
(low-level frames, so the motion of every primitive is visible), a PNG contact sheet (one row per task:
the start and the end of each primitive), `success.png` and `summary.csv`; prints a success table.
"""

from __future__ import annotations

import csv
import time
from dataclasses import dataclass
from pathlib import Path

import imageio.v2 as imageio
import numpy as np

import raps
from raps.scripted import kitchen, metaworld, run_solution

#: Every scripted solution the demo shows: the paper's six Meta-World tasks, the nine Kitchen tasks
#: and robosuite Lift (on two arms, the same script) and Door (each suite only when
#: installed).
SOLUTIONS = dict(metaworld.SOLUTIONS)
if "kitchen" in raps.suites.available_suites():
    SOLUTIONS.update(kitchen.SOLUTIONS)
#: Demo label -> (task id, robot); robot None for the suites without a choice of arm.
DEMOS: dict[str, tuple[str, str | None]] = {task: (task, None) for task in SOLUTIONS}
if "robosuite" in raps.suites.available_suites():
    from raps.scripted import robosuite as _robosuite

    SOLUTIONS.update(_robosuite.SOLUTIONS)
    DEMOS.update(
        {
            "robosuite-lift-Panda": ("robosuite-lift", "Panda"),
            "robosuite-lift-XArm7": ("robosuite-lift", "XArm7"),
            "robosuite-door-Panda": ("robosuite-door", "Panda"),
        }
    )


@dataclass
class DemoConfig:
    out: Path = Path("demo_out")
    """Output directory (created; existing files of the same names are replaced, nothing else)."""
    seeds: int = 5
    """Seeds per task for the success table (the video shows the first)."""
    video_size: int = 256
    """Edge of the video frames in pixels."""
    record_every: int = 20
    """Record one video frame every this many low-level steps."""
    train_steps: int = 4000
    """SAC over primitives from state on metaworld-drawer-close (0: skip the training part)."""
    train_task: str = "metaworld-drawer-close"


def _episode_frames(
    task: str, seed: int, cfg: DemoConfig, robot: str | None = None
) -> tuple[bool, list[str], list[np.ndarray], list]:
    env = raps.make(
        task,
        obs="state",
        seed=seed,
        robot=robot,
        render_mode="rgb_array_list",
        render_size=cfg.video_size,
        record_every=cfg.record_every,
    )
    env.reset(seed=seed)
    frames = env.render()
    keyframes = [frames[0]]
    success, names = False, []
    for action in SOLUTIONS[task](env.unwrapped):
        _, _, terminated, truncated, info = env.step(action)
        new = env.render()
        frames += new
        keyframes.append(new[-1])
        names.append(info["primitive"])
        success = success or info["success"]
        if terminated or truncated:
            break
    env.close()
    return success, names, frames, keyframes


def _label(frame: np.ndarray, ok: bool) -> np.ndarray:
    out = frame.copy()
    out[:6, :] = (40, 200, 40) if ok else (220, 40, 40)  # a green / red bar marks success
    return out


def train_part(cfg: DemoConfig) -> Path:
    """A short SAC run over primitives from state: learning curve PNG + eval video."""
    from raps.agents.sb3 import SACConfig
    from raps.analysis.plots import load_metrics, plot_runs
    from raps.train import TrainConfig, train

    run_dir = cfg.out / "sac-run"
    tc = TrainConfig(
        task=cfg.train_task,
        algo="sac",
        control="primitives",
        obs="state",
        total_steps=cfg.train_steps,
        seed=0,
        run_dir=run_dir,
        force=run_dir.exists(),
        device="cpu",
        log_every=250,
        eval_every=500,
        eval_episodes=1,
        checkpoint_every=cfg.train_steps,
        sac=SACConfig(learning_starts=500),
    )
    print(f"training SAC over primitives on {cfg.train_task} from state for {cfg.train_steps} steps ...")
    run = train(tc)
    curve = plot_runs(
        [run],
        cfg.out / "learning_curve.png",
        metric="train_success",
        title=f"SAC over primitives, {cfg.train_task} (state): training success",
    )
    rows = [r for r in load_metrics(run) if r["eval_success"] != ""]
    print(
        f"learning curve: {curve}; last eval success {rows[-1]['eval_success']}, videos in {run / 'videos'}"
    )
    return run


def run(cfg: DemoConfig) -> list[dict]:
    cfg.out.mkdir(parents=True, exist_ok=True)
    if cfg.train_steps > 0:
        train_part(cfg)
    rows, sheet_rows = [], []
    for label in sorted(DEMOS):
        task, robot = DEMOS[label]
        t0 = time.perf_counter()
        ok, names, frames, keyframes = _episode_frames(task, 0, cfg, robot)
        imageio.mimwrite(cfg.out / f"{label}.mp4", frames, fps=30, macro_block_size=16)
        sheet_rows.append((label, ok, [_label(k, ok) for k in keyframes]))
        wins = int(ok)
        for seed in range(1, cfg.seeds):
            env = raps.make(task, obs="state", seed=seed, robot=robot)
            wins += run_solution(env, task)[0]
            env.close()
        rows.append(
            {
                "task": label,
                "success": wins / cfg.seeds,
                "seeds": cfg.seeds,
                "primitives": " ".join(names),
                "seconds": round(time.perf_counter() - t0, 2),
            }
        )
        print(f"{label:28s} success {wins}/{cfg.seeds}  [{' '.join(names)}]")
    _contact_sheet(sheet_rows, cfg.out / "contact_sheet.png")
    with open(cfg.out / "summary.csv", "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    _plot(rows, cfg.out / "success.png")
    print(f"wrote {len(rows)} videos, contact_sheet.png, success.png and summary.csv to {cfg.out}/")
    return rows


#: Keyframes per line of the contact sheet; longer episodes (multi-task: 16) wrap onto more lines.
SHEET_COLUMNS = 8


def _contact_sheet(rows: list[tuple[str, bool, list[np.ndarray]]], path: Path) -> None:
    """One block per task: its name and success on the left, then the frame at the start and after each
    primitive, wrapped at `SHEET_COLUMNS`; cells past a task's last frame stay empty (white)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    lines = []  # (label or "", ok, frames of one line)
    for label, ok, frames in rows:
        for start in range(0, len(frames), SHEET_COLUMNS):
            lines.append((label if start == 0 else "", ok, frames[start : start + SHEET_COLUMNS]))
    columns = min(SHEET_COLUMNS, max(len(f) for _, _, f in lines))
    cell, label_width = 1.1, 2.6  # inches
    fig = plt.figure(figsize=(label_width + columns * cell, len(lines) * cell))
    grid = fig.add_gridspec(len(lines), columns + 1, width_ratios=[label_width / cell] + [1] * columns)
    for i, (label, ok, frames) in enumerate(lines):
        if label:
            ax = fig.add_subplot(grid[i, 0])
            ax.axis("off")
            ax.text(0.98, 0.62, label, ha="right", va="center", fontsize=8, transform=ax.transAxes)
            verdict, color = ("success", "tab:green") if ok else ("failed", "tab:red")
            ax.text(
                0.98, 0.32, verdict, ha="right", va="center", fontsize=8, color=color, transform=ax.transAxes
            )
        for j, frame in enumerate(frames):
            ax = fig.add_subplot(grid[i, j + 1])
            ax.imshow(frame)
            ax.axis("off")
    fig.subplots_adjust(left=0.005, right=0.995, top=0.995, bottom=0.005, wspace=0.03, hspace=0.06)
    fig.savefig(path, dpi=100)
    plt.close(fig)


def _plot(rows: list[dict], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(9, 3.4))
    names = [r["task"].replace("metaworld-", "mw-") for r in rows]
    ax.bar(names, [r["success"] for r in rows], color="tab:green")
    ax.set_ylim(0, 1.05)
    ax.set_ylabel("success rate")
    ax.set_title(f"Scripted primitive solutions ({rows[0]['seeds']} seeds each)")
    ax.tick_params(axis="x", rotation=20)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
