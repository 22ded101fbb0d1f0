# Written by scripts/demos_arm.py from experiments/metaworld-50-seeds.yaml and the sweep metaworld-50-seeds-cpu:
# its trials under variant rl (reused with --reuse), and RL over primitives with the planner's
# plans as demonstrations (plan-demos) on the 31 tasks with a plan that plain RL did not
# solve. The source file's comments say what its settings are for.
name: metaworld-50-seeds-demos
description: 'Every Meta-World v3 task: RL over primitives vs raw actions, sparse reward. The paper: primitives
  solve or make progress on up to 43 tasks, raw actions on few.'
base: {reward: sparse, task_seed: 42}
grid:
  task: [metaworld-assembly, metaworld-basketball, metaworld-bin-picking, metaworld-box-close, metaworld-button-press,
    metaworld-button-press-topdown, metaworld-button-press-topdown-wall, metaworld-button-press-wall, metaworld-coffee-button,
    metaworld-coffee-pull, metaworld-coffee-push, metaworld-dial-turn, metaworld-disassemble, metaworld-door-close,
    metaworld-door-lock, metaworld-door-open, metaworld-door-unlock, metaworld-drawer-close, metaworld-drawer-open,
    metaworld-faucet-close, metaworld-faucet-open, metaworld-hammer, metaworld-hand-insert, metaworld-handle-press,
    metaworld-handle-press-side, metaworld-handle-pull, metaworld-handle-pull-side, metaworld-lever-pull, metaworld-peg-insert-side,
    metaworld-peg-unplug-side, metaworld-pick-out-of-hole, metaworld-pick-place, metaworld-pick-place-wall, metaworld-plate-slide,
    metaworld-plate-slide-back, metaworld-plate-slide-back-side, metaworld-plate-slide-side, metaworld-push, metaworld-push-back,
    metaworld-push-wall, metaworld-reach, metaworld-reach-wall, metaworld-shelf-place, metaworld-soccer, metaworld-stick-pull,
    metaworld-stick-push, metaworld-sweep, metaworld-sweep-into, metaworld-window-close, metaworld-window-open]
  control: [primitives, raw]
  variant: [rl]
variants:
  rl: {}
  plan-demos: {sac.demos: 20, sac.demo_plans: docs/results/metaworld-50/plans, sac.bc_steps: 2000, sac.self_imitation: 5.0}
max_failures: 1
claims:
- claim: Primitives solve or make progress on many more tasks than raw actions
  metric: progress
  left: {control: primitives, variant: rl}
  op: '>'
  right: {control: raw, variant: rl}
  across: task
- claim: Raw actions struggle to make progress on most tasks (progress on fewer than half)
  metric: progress
  left: {control: raw, variant: rl}
  op: <
  right: 0.5
  across: task
- claim: Primitives solve or make progress on up to 43 of the 50 tasks (at least 86% of them)
  metric: progress
  left: {control: primitives, variant: rl}
  op: '>='
  right: 0.86
  across: task
- claim: Primitives solve more tasks than raw actions (late success >= 0.8)
  metric: solved
  left: {control: primitives, variant: rl}
  op: '>'
  right: {control: raw, variant: rl}
  across: task
- claim: Primitives beat raw actions in late success on most tasks (per task, seeds as runs)
  left: {control: primitives, variant: rl}
  op: '>'
  right: {control: raw, variant: rl}
  holds: most
scales:
  cpu:
    extra_grids:
    - seed: [1, 2]
      task: [metaworld-button-press, metaworld-button-press-wall, metaworld-coffee-button, metaworld-dial-turn,
        metaworld-door-close, metaworld-door-unlock, metaworld-drawer-close, metaworld-drawer-open, metaworld-faucet-open,
        metaworld-hammer, metaworld-handle-press, metaworld-handle-press-side, metaworld-plate-slide, metaworld-plate-slide-side,
        metaworld-reach, metaworld-reach-wall, metaworld-window-close, metaworld-window-open]
    - variant: [plan-demos]
      control: [primitives]
      task: [metaworld-button-press, metaworld-button-press-topdown, metaworld-button-press-topdown-wall, metaworld-button-press-wall,
        metaworld-coffee-button, metaworld-coffee-pull, metaworld-dial-turn, metaworld-door-lock, metaworld-drawer-open,
        metaworld-faucet-close, metaworld-faucet-open, metaworld-hammer, metaworld-hand-insert, metaworld-handle-press-side,
        metaworld-handle-pull, metaworld-handle-pull-side, metaworld-lever-pull, metaworld-peg-unplug-side, metaworld-pick-out-of-hole,
        metaworld-pick-place-wall, metaworld-plate-slide, metaworld-plate-slide-back, metaworld-plate-slide-back-side,
        metaworld-plate-slide-side, metaworld-push, metaworld-reach, metaworld-reach-wall, metaworld-soccer, metaworld-stick-push,
        metaworld-sweep-into, metaworld-window-close]
      seed: [0]
    base: {algo: sac, obs: state, video: false, eval_count: 10, eval_starts: offsets, eval_episodes: 5, checkpoint_every: 5000}
    grid:
      seed: [0]
    when:
    - if: {control: primitives}
      set: {total_steps: 14000, log_every: 250}
    - if: {control: raw}
      set: {total_steps: 21000, log_every: 2500}
    resources: {cpus: 1}
    claims:
    - claim: With the planner's solutions as demonstrations, RL over primitives solves some of the tasks that plain
        RL over primitives did not (the tasks it was run on)
      metric: solved
      left: {control: primitives, variant: plan-demos}
      op: '>'
      right: 0
      across: task
  full:
    base: {algo: dreamer, obs: pixels, eval_every: 10000, log_every: 5000, eval_episodes: 5, checkpoint_every: 50000}
    grid:
      seed: [0, 1, 2]
    when:
    - if: {control: primitives}
      set: {total_steps: 1200000}
    - if: {control: raw}
      set: {total_steps: 5010000, eval_every: 100000, log_every: 50000, checkpoint_every: 500000}
    resources: {cpus: 4, gpus: 0.5}
