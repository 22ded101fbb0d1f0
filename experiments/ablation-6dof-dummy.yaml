# Ablation (appendix B, Fig. 15): the dummy primitive with 3-DOF (position) or 6-DOF (position + roll-pitch-yaw) control, Kitchen.
name: ablation-6dof-dummy
description: >-
  Kitchen subtasks over primitives with the 3-DOF dummy primitive (the paper's default) and a 6-DOF one.
base:
  reward: sparse
  control: primitives
grid:
  # Seed first, as in kitchen-single: a partial sweep has both arms on every task for its finished seeds.
  seed: [0, 1, 2]
  task: [kitchen-slide-cabinet, kitchen-microwave, kitchen-kettle, kitchen-hinge-cabinet,
         kitchen-top-left-burner, kitchen-bottom-left-burner, kitchen-light-switch]
  dummy: [3dof, 6dof]
max_failures: 1
claims:
  - claim: A 6-DOF dummy primitive performs about the same as the 3-DOF one (Fig. 15; within 0.2)
    left: {dummy: 6dof}
    op: "~"
    tolerance: 0.2
    right: {dummy: 3dof}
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
