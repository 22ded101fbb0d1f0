# The paper's six Meta-World tasks (appendix C.2): primitives vs raw actions, sparse success reward,
# single-task mode with one placement for every seed (the original code builds each task with seed 42).
name: metaworld-six
description: >-
  Meta-World drawer-close, hand-insert, soccer, sweep-into, assembly, disassemble: RL over primitives
  vs raw actions (3-D position deltas + gripper), sparse reward, placement of task seed 42.
base:
  reward: sparse
  task_seed: 42
grid:
  task: [metaworld-drawer-close, metaworld-hand-insert, metaworld-soccer, metaworld-sweep-into,
         metaworld-assembly, metaworld-disassemble]
  control: [primitives, raw]
  seed: [0, 1, 2]
max_failures: 1
claims:
  - claim: Primitives beat raw actions in late success (appendix A, Fig. 3)
    left: {control: primitives}
    op: ">"
    right: {control: raw}
    holds: most
  - claim: Primitives reach success 0.5 in fewer env steps than raw actions
    metric: env_steps_to_0.5
    left: {control: primitives}
    op: "<"
    right: {control: raw}
    holds: most
  - claim: Primitives reach success 0.5 sooner in CPU time than raw actions
    metric: cpu_time_to_0.5
    left: {control: primitives}
    op: "<"
    right: {control: raw}
    holds: most
scales:
  cpu:
    # Fits a 2-core machine: SAC from state, 15 CPU minutes a run, two runs at a time (36 runs: ~4.5 h).
    # One evaluation protocol for both action spaces: 15 evaluations, one per CPU minute, of 5 episodes
    # from seeded hand offsets (the same for every run).
    base: {algo: sac, obs: state, total_steps: 10000000, max_cpu_minutes: 15, video: false,
           eval_count: 15, eval_starts: offsets, eval_episodes: 5, checkpoint_every: 5000}
    when:
      - if: {control: primitives}
        set: {log_every: 250}
      - if: {control: raw}
        set: {log_every: 2500}
    resources: {cpus: 1}
  full:
    # The paper's: Dreamer from 64x64 pixels, the original code's budgets (Dreamer over primitives
    # 1000 epochs x 20 loops x 60 steps = 1.2M env steps; raw 500 x 2 x 5,010 = 5.01M).
    base: {algo: dreamer, obs: pixels, eval_every: 10000, log_every: 5000, eval_episodes: 5,
           checkpoint_every: 50000}
    when:
      - if: {control: primitives}
        set: {total_steps: 1200000}
      - if: {control: raw}
        set: {total_steps: 5010000, eval_every: 100000, log_every: 50000, checkpoint_every: 500000}
    resources: {cpus: 4, gpus: 0.5}
