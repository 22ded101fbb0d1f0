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
    # SAC from state, two at a time, each trial 20 CPU minutes of the family 23 VM (AMD EPYC, Zen 1),
    # fixed as env steps per task and arm so that a trial is the same work on every CPU kind. That VM's
    # SAC rates under the lean OSC (one 4-CPU-minute run each, 2026-12-23, sweeps sharing the cores; the
    # update is ~80 ms there): Lift 3.85 primitive decisions / 12.5 raw steps per CPU second after the
    # first update, Door 2.63 / 11.7. So Lift 4,500 decisions vs 15,000 raw steps (30 episodes of 500),
    # Door 3,000 vs 14,000; 500 random decisions or steps before the first update (the default 2,500
    # would be most of a primitive budget). 12 runs: ~4 CPU-hours. 20 evaluations on that step grid from
    # seeded hand offsets, one episode each (an episode over primitives costs about a CPU second).
    base: {algo: sac, obs: state, sac.learning_starts: 500, video: false, eval_count: 20,
           eval_starts: offsets, eval_episodes: 1, checkpoint_every: 1000}
    when:
      - if: {control: primitives}
        set: {log_every: 100}
      - if: {control: raw}
        set: {log_every: 500}
      - if: {task: robosuite-lift, control: primitives}
        set: {total_steps: 4500}
      - if: {task: robosuite-lift, control: raw}
        set: {total_steps: 15000}
      - if: {task: robosuite-door, control: primitives}
        set: {total_steps: 3000}
      - if: {task: robosuite-door, control: raw}
        set: {total_steps: 14000}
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
