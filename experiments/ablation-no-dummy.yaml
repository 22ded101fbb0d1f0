# Ablation (appendix B, Fig. 14): RAPS with and without the dummy primitive move_delta_ee_pose, Kitchen.
name: ablation-no-dummy
description: >-
  Kitchen subtasks over primitives with the 3-DOF dummy primitive (the paper's default) and without it.
base:
  reward: sparse
  control: primitives
grid:
  task: [kitchen-slide-cabinet, kitchen-microwave, kitchen-kettle, kitchen-hinge-cabinet,
         kitchen-top-left-burner, kitchen-bottom-left-burner, kitchen-light-switch]
  dummy: [3dof, none]
  seed: [0, 1, 2]
max_failures: 1
claims:
  - claim: Removing the dummy primitive hurts final success (Fig. 14)
    left: {dummy: 3dof}
    op: ">"
    right: {dummy: none}
  - claim: Without the dummy primitive hinge-cabinet is not solved (Fig. 14)
    metric: best_success
    left: {dummy: none, task: kitchen-hinge-cabinet}
    op: "<"
    right: 0.5
scales:
  cpu:
    # The learner and evaluation of kitchen-single's primitive runs (the Kitchen pilot's choice: SAC from
    # state with self-imitation, beyond the paper), 15 minutes a run, two at a time (42 runs: ~5.3 h);
    # `--reuse` kitchen-single's sweep takes the 3-DOF dummy cells from it.
    base: {algo: sac, sac.self_imitation: 5.0, obs: state, total_steps: 10000000, max_minutes: 15,
           video: false, eval_every: 1000, log_every: 500, eval_episodes: 5, checkpoint_every: 5000}
    resources: {cpus: 1}
  full:
    # Dreamer from 64x64 pixels, the Kitchen budget of the original code (300k primitive steps).
    base: {algo: dreamer, obs: pixels, total_steps: 300000, eval_every: 10000, log_every: 5000,
           eval_episodes: 5, checkpoint_every: 50000}
    resources: {cpus: 4, gpus: 0.5}
