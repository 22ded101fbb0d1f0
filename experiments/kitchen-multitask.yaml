# Kitchen sequential multi-task (appendix C.1): four subtasks per 15-primitive episode, +1 per subtask.
name: kitchen-multitask
description: >-
  Kitchen multi-task 1 (microwave, kettle, light-switch, top-left-burner) and 2 (hinge-cabinet,
  slide-cabinet, bottom-left-burner, light-switch): primitives vs raw actions, sparse reward.
base:
  reward: sparse
grid:
  # Seed first and control last, as in kitchen-single: a partial sweep has compared both action spaces
  # on both task sets for its finished seeds, and each pair running side by side is one cell.
  seed: [0, 1, 2]
  task: [kitchen-multitask-1, kitchen-multitask-2]
  control: [primitives, raw]
max_failures: 1
claims:
  - claim: Primitives collect more subtasks than raw actions (late eval return, Fig. 4)
    metric: late_return
    left: {control: primitives}
    op: ">"
    right: {control: raw}
    holds: all
scales:
  cpu:
    # The Kitchen pilot's learner (SAC from state with self-imitation, beyond the paper), two seeds,
    # 20 CPU minutes a run for either action space (an episode is 15 primitives, three single tasks'
    # worth), two at a time (8 runs: ~80 min); 20 evaluations, one per CPU minute, of 5 episodes from
    # seeded hand offsets.
    grid:
      seed: [0, 1]
    base: {algo: sac, sac.self_imitation: 5.0, obs: state, total_steps: 10000000, max_cpu_minutes: 20,
           video: false, eval_count: 20, eval_starts: offsets, eval_episodes: 5, checkpoint_every: 4500}
    when:
      - if: {control: primitives}
        set: {log_every: 750}
      - if: {control: raw}
        set: {log_every: 2800}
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
