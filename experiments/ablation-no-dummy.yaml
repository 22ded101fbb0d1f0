# Ablation (appendix B, Fig. 14): RAPS with and without the dummy primitive move_delta_ee_pose, Kitchen.
name: ablation-no-dummy
description: >-
  Kitchen subtasks over primitives with the 3-DOF dummy primitive (the paper's default) and without it.
base:
  reward: sparse
  control: primitives
grid:
  # Seed first, as in kitchen-single: a partial sweep has both arms on every task for its finished seeds.
  seed: [0, 1, 2]
  task: [kitchen-slide-cabinet, kitchen-microwave, kitchen-kettle, kitchen-hinge-cabinet,
         kitchen-top-left-burner, kitchen-bottom-left-burner, kitchen-light-switch]
  dummy: [3dof, none]
max_failures: 1
claims:
  - claim: Removing the dummy primitive hurts late success (Fig. 14)
    left: {dummy: 3dof}
    op: ">"
    right: {dummy: none}
scales:
  cpu:
    # The learner and evaluation of kitchen-single's primitive runs (the Kitchen pilot's choice: SAC from
    # state with self-imitation, beyond the paper), 15 CPU minutes a run, two at a time, on the subtasks
    # whose primitive runs learned at seed 0 (the Kitchen pilot's self-imitation runs: final eval success
    # >= 0.5 and at least two evaluations >= 0.5, since one success is not a solved task; light-switch
    # succeeded at its last evaluation only): an ablation of a task no arm solves shows nothing.
    # `--reuse` kitchen-single's sweep takes the 3-DOF dummy cells from it, so 9 runs are new (~70 min).
    grid:
      task: [kitchen-slide-cabinet, kitchen-microwave, kitchen-kettle]
    base: {algo: sac, sac.self_imitation: 5.0, obs: state, total_steps: 10000000, max_cpu_minutes: 15,
           video: false, eval_count: 15, eval_starts: offsets, log_every: 500, eval_episodes: 5,
           checkpoint_every: 5000}
    resources: {cpus: 1}
  full:
    # Dreamer from 64x64 pixels, the Kitchen budget of the original code (300k primitive steps).
    base: {algo: dreamer, obs: pixels, total_steps: 300000, eval_every: 10000, log_every: 5000,
           eval_episodes: 5, checkpoint_every: 50000}
    resources: {cpus: 4, gpus: 0.5}
    claims:
      # Not at the cpu scale, whose grid has only the subtasks the 3-DOF arm learned (hinge-cabinet is
      # not one of them there).
      - claim: Without the dummy primitive hinge-cabinet is not solved (Fig. 14)
        metric: best_success
        left: {dummy: none, task: kitchen-hinge-cabinet}
        op: "<"
        right: 0.5
