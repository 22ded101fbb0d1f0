# All 50 Meta-World tasks (appendix, the 50-task figure): primitives vs raw actions, sparse reward,
# one placement per task for every seed (task seed 42, as the original code builds every task).
name: metaworld-50-seeds
description: >-
  Every Meta-World v3 task: RL over primitives vs raw actions, sparse reward. The paper: primitives
  solve or make progress on up to 43 tasks, raw actions on few.
base:
  reward: sparse
  task_seed: 42
grid:
  task: [metaworld-assembly, metaworld-basketball, metaworld-bin-picking, metaworld-box-close, metaworld-button-press, metaworld-button-press-topdown, metaworld-button-press-topdown-wall, metaworld-button-press-wall, metaworld-coffee-button, metaworld-coffee-pull, metaworld-coffee-push, metaworld-dial-turn, metaworld-disassemble, metaworld-door-close, metaworld-door-lock, metaworld-door-open, metaworld-door-unlock, metaworld-drawer-close, metaworld-drawer-open, metaworld-faucet-close, metaworld-faucet-open, metaworld-hammer, metaworld-hand-insert, metaworld-handle-press, metaworld-handle-press-side, metaworld-handle-pull, metaworld-handle-pull-side, metaworld-lever-pull, metaworld-peg-insert-side, metaworld-peg-unplug-side, metaworld-pick-out-of-hole, metaworld-pick-place, metaworld-pick-place-wall, metaworld-plate-slide, metaworld-plate-slide-back, metaworld-plate-slide-back-side, metaworld-plate-slide-side, metaworld-push, metaworld-push-back, metaworld-push-wall, metaworld-reach, metaworld-reach-wall, metaworld-shelf-place, metaworld-soccer, metaworld-stick-pull, metaworld-stick-push, metaworld-sweep, metaworld-sweep-into, metaworld-window-close, metaworld-window-open]
  control: [primitives, raw]
max_failures: 1
claims:
  # The figure's statements, as counts of tasks (`across: task`: each task weighs the share of its runs
  # that did, the interval resamples tasks). Per run: progress = an evaluation after the first update
  # succeeded; solved = late success >= 0.8 (the caption defines neither).
  - claim: Primitives solve or make progress on many more tasks than raw actions
    metric: progress
    left: {control: primitives}
    op: ">"
    right: {control: raw}
    across: task
  - claim: Raw actions struggle to make progress on most tasks (progress on fewer than half)
    metric: progress
    left: {control: raw}
    op: "<"
    right: 0.5
    across: task
  - claim: Primitives solve or make progress on up to 43 of the 50 tasks (at least 86% of them)
    metric: progress
    left: {control: primitives}
    op: ">="
    right: 0.86
    across: task
  - claim: Primitives solve more tasks than raw actions (late success >= 0.8)
    metric: solved
    left: {control: primitives}
    op: ">"
    right: {control: raw}
    across: task
  - claim: Primitives beat raw actions in late success on most tasks (per task, seeds as runs)
    left: {control: primitives}
    op: ">"
    right: {control: raw}
    holds: most
scales:
  cpu:
    # Stage 2 (scripts/more_seeds.py): seeds [1, 2] on the 18 tasks where a stage-1 run
    # made progress; the grid's trials are stage 1's (raps sweep ... --reuse STAGE1_SWEEP).
    extra_grids:
      - seed: [1, 2]
        task: [metaworld-button-press, metaworld-button-press-wall, metaworld-coffee-button, metaworld-dial-turn, metaworld-door-close, metaworld-door-unlock, metaworld-drawer-close, metaworld-drawer-open, metaworld-faucet-open, metaworld-hammer, metaworld-handle-press, metaworld-handle-press-side, metaworld-plate-slide, metaworld-plate-slide-side, metaworld-reach, metaworld-reach-wall, metaworld-window-close, metaworld-window-open]
    # SAC from state, one seed, budgets in env steps: what 10 CPU minutes bought each arm on the 2-core
    # AMD EPYC VM of the first trials (family 25 model 1; median over its 10 finished time-budgeted
    # trials: 13,855 primitive, 21,250 raw env steps). A CPU-time budget is not the same amount of work
    # on the other CPU kinds a long sweep meets (a family 23 VM did 2.3x less per CPU second), and an
    # env-step budget also makes every trial exactly reproducible. 10 evaluations evenly over the
    # budget, 5 episodes each from seeded hand offsets, for both action spaces.
    base: {algo: sac, obs: state, video: false, eval_count: 10, eval_starts: offsets, eval_episodes: 5,
           checkpoint_every: 5000}
    grid:
      seed: [0]
    when:
      - if: {control: primitives}
        set: {total_steps: 14000, log_every: 250}
      - if: {control: raw}
        set: {total_steps: 21000, log_every: 2500}
    resources: {cpus: 1}
  full:
    # Dreamer from 64x64 pixels, the budgets of the six-task experiment (1.2M / 5.01M env steps).
    base: {algo: dreamer, obs: pixels, eval_every: 10000, log_every: 5000, eval_episodes: 5,
           checkpoint_every: 50000}
    grid:
      seed: [0, 1, 2]
    when:
      - if: {control: primitives}
        set: {total_steps: 1200000}
      - if: {control: raw}
        set: {total_steps: 5010000, eval_every: 100000, log_every: 50000, checkpoint_every: 500000}
    resources: {cpus: 4, gpus: 0.5}
