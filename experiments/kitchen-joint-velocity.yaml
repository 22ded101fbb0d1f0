# Kitchen with the scene's own joint-velocity actuation (appendix C.1: "RL cannot solve Kitchen with
# joint velocity control"): two subtasks, one seed, beside kitchen-single's primitives and raw runs of the
# same algorithm and budget.
name: kitchen-joint-velocity
description: >-
  Franka Kitchen microwave and kettle with joint-velocity control (the 9-D actuation the Kitchen scene
  ships), sparse reward: the paper's third action space, reported as unsolved by RL.
base:
  reward: sparse
grid:
  task: [kitchen-microwave, kitchen-kettle]
  control: [joint_velocity]
  seed: [0]
max_failures: 1
claims:
  - claim: RL does not solve Kitchen with joint-velocity control (late eval success < 0.5; appendix C.1)
    left: {control: joint_velocity}
    op: "<"
    right: 0.5
    holds: all
scales:
  cpu:
    # As kitchen-single's raw runs: the Kitchen pilot's learner (SAC from state with self-imitation,
    # beyond the paper), 15 CPU minutes a run, two at a time (2 runs: ~16 min). Evaluated from the
    # scene's reset: the hand offsets of the other arms' evaluations move the hand through the mocap
    # weld, which this control turns off, so raps train refuses them here. (The runs of 2026-12-21 in
    # docs/results/kitchen/kitchen-joint-velocity were given offsets before that check existed; their
    # hands did not follow them: a (+3, +3, +3) cm offset moved the hand (0, -0.1, -1.3) cm.)
    base: {algo: sac, sac.self_imitation: 5.0, obs: state, total_steps: 10000000, max_cpu_minutes: 15,
           video: false, eval_count: 15, eval_starts: reset, eval_episodes: 5, log_every: 2800,
           checkpoint_every: 5000}
    resources: {cpus: 1}
  full:
    # From 64x64 pixels, Dreamer with the raw budget of the original code (250 x 7 x 1,405 steps).
    base: {algo: dreamer, obs: pixels, total_steps: 2458750, eval_every: 10000, log_every: 5000,
           eval_episodes: 5, checkpoint_every: 50000}
    resources: {cpus: 4, gpus: 0.5}
