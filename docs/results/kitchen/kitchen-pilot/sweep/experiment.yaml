# Pilot for the Kitchen reproduction (issue: Kitchen at CPU scale): which algorithm and budget find
# and then hold a Kitchen solution over primitives. One seed per subtask, sparse reward, state
# observations, 15 minutes a run: plain SAC (the paper's SAC, from state here), SAC with self-imitation
# (beyond the paper: it keeps the actions of the agent's own successful episodes) and Dreamer from
# state with one update per primitive (the paper's algorithm, from state here). The algorithm the
# kitchen-single, kitchen-multitask and ablation sweeps use is chosen from this pilot's report.
name: kitchen-pilot
description: >-
  Franka Kitchen's seven subtasks over primitives, one seed: SAC vs SAC with self-imitation (beyond
  the paper) vs Dreamer from state, sparse reward, 15 minutes a run.
base:
  reward: sparse
  control: primitives
grid:
  task: [kitchen-slide-cabinet, kitchen-microwave, kitchen-kettle, kitchen-hinge-cabinet,
         kitchen-top-left-burner, kitchen-bottom-left-burner, kitchen-light-switch]
  variant: [sac, sac-self-imitation, dreamer]
  seed: [0]
variants:
  sac: {algo: sac}
  # Weight 5: the setting that held sweep-into's solution in docs/benchmarks.md.
  sac-self-imitation: {algo: sac, sac.self_imitation: 5.0}
  dreamer: {algo: dreamer}
max_failures: 1
claims:
  - claim: Dreamer from state has a higher late eval success than plain SAC
    left: {variant: dreamer}
    op: ">"
    right: {variant: sac}
    holds: most
scales:
  cpu:
    # 21 runs of 15 minutes, two at a time: ~2.6 h. Five evaluation episodes, so that a chance success
    # is not read as a solved task.
    base: {obs: state, total_steps: 10000000, max_minutes: 15, video: false, eval_episodes: 5,
           eval_every: 1000, log_every: 500, checkpoint_every: 5000}
    when:
      # Dreamer makes ~15x fewer env steps in the same time (one 500 x 6 update per primitive).
      - if: {variant: dreamer}
        set: {eval_every: 250, log_every: 125, checkpoint_every: 1000}
    resources: {cpus: 1}
    claims:
      - claim: Self-imitation (beyond the paper) has a higher late eval success than plain SAC
        left: {variant: sac-self-imitation}
        op: ">"
        right: {variant: sac}
        holds: most
      - claim: Self-imitation (beyond the paper) has a best eval success at least plain SAC's
        metric: best_success
        left: {variant: sac-self-imitation}
        op: ">="
        right: {variant: sac}
        holds: most
  full:
    # From 64x64 pixels with the original code's budgets; self-imitation is state-only, so it drops out.
    grid:
      variant: [sac, dreamer]
    base: {obs: pixels, eval_every: 10000, log_every: 5000, eval_episodes: 5, checkpoint_every: 50000}
    when:
      - if: {variant: sac}
        set: {total_steps: 250000}
      - if: {variant: dreamer}
        set: {total_steps: 300000}
    resources: {cpus: 4, gpus: 0.5}
