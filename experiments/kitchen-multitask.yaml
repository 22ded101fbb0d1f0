# Kitchen sequential multi-task (appendix C.1): four subtasks per 15-primitive episode, +1 per subtask.
name: kitchen-multitask
description: >-
  Kitchen multi-task 1 (microwave, kettle, light-switch, top-left-burner) and 2 (hinge-cabinet,
  slide-cabinet, bottom-left-burner, light-switch): primitives vs raw actions, sparse reward.
base:
  reward: sparse
grid:
  task: [kitchen-multitask-1, kitchen-multitask-2]
  control: [primitives, raw]
  seed: [0, 1, 2]
max_failures: 1
claims:
  - claim: Primitives collect more subtasks than raw actions (final eval return, Fig. 4)
    metric: final_return
    left: {control: primitives}
    op: ">"
    right: {control: raw}
    holds: all
scales:
  cpu:
    # The Kitchen pilot's learner (SAC from state with self-imitation, beyond the paper), 20 minutes a
    # run, two at a time (12 runs: ~2 h).
    base: {algo: sac, sac.self_imitation: 5.0, obs: state, total_steps: 10000000, max_minutes: 20,
           video: false, eval_episodes: 5, checkpoint_every: 4500}
    when:
      - if: {control: primitives}
        set: {eval_every: 1500, log_every: 750}
      - if: {control: raw}
        set: {eval_every: 5600, log_every: 2800}
    resources: {cpus: 1}
  full:
    # Dreamer from 64x64 pixels; the original code's budgets: 1000 epochs x 13 x 90 = 1.17M primitive
    # steps (horizon 15), raw 250 x 7 x 1,405 = 2.46M steps.
    base: {algo: dreamer, obs: pixels, eval_every: 15000, log_every: 7500, eval_episodes: 5,
           checkpoint_every: 75000}
    when:
      - if: {control: primitives}
        set: {total_steps: 1170000}
      - if: {control: raw}
        set: {total_steps: 2458750}
    resources: {cpus: 4, gpus: 0.5}
