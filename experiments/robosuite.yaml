# robosuite Lift and Door (appendix C.3): OSC position control, initial-state randomization on, sparse.
name: robosuite
description: >-
  robosuite Lift (controller at 40 Hz) and Door (max delta 0.1 m) on the Panda: primitives vs raw
  OSC position deltas, sparse reward.
base:
  reward: sparse
grid:
  task: [robosuite-lift, robosuite-door]
  control: [primitives, raw]
  seed: [0, 1, 2]
max_failures: 1
claims:
  - claim: Primitives beat raw actions in final success
    left: {control: primitives}
    op: ">"
    right: {control: raw}
    holds: all
scales:
  cpu:
    # SAC from state, 20 CPU minutes a run, two at a time (12 runs: ~2 h). Under the lean OSC (the
    # default) a primitive costs 0.12-0.18 CPU s of simulation (5.5-8.6 primitive steps per CPU second),
    # so expect ~6,000 primitive env steps per run with SAC's updates. 20 evaluations, one per CPU
    # minute, from seeded hand offsets; one episode each, since an evaluation episode over primitives
    # costs about a CPU second of the budget.
    base: {algo: sac, obs: state, total_steps: 10000000, max_cpu_minutes: 20, video: false,
           eval_count: 20, eval_starts: offsets, eval_episodes: 1, checkpoint_every: 1000}
    when:
      - if: {control: primitives}
        set: {log_every: 100}
      - if: {control: raw}
        set: {log_every: 2500}
    resources: {cpus: 1}
  full:
    # Dreamer from 64x64 pixels; the original code's budgets: 1000 x 20 x 60 = 1.2M primitive steps,
    # raw 100 epochs x 2 x 5,010 = 1.0M steps.
    base: {algo: dreamer, obs: pixels, eval_every: 10000, log_every: 5000, eval_episodes: 5,
           checkpoint_every: 50000}
    when:
      - if: {control: primitives}
        set: {total_steps: 1200000}
      - if: {control: raw}
        set: {total_steps: 1002000, eval_every: 50000, log_every: 25000, checkpoint_every: 250000}
    resources: {cpus: 4, gpus: 0.5}
