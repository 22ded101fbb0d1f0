# The paper's learned-prior baselines on Kitchen (appendix, Figs. 3 and 18): RAPS vs SPiRL-CL (a skill VAE
# with a closed-loop decoder and a learned skill prior; SAC in the skill space regularised towards it) vs
# PARROT (a state-conditioned flow; SAC in its latent), sparse reward (raw actions: kitchen-single). Both priors are
# trained once on one offline dataset and shared by every trial; make them first, from the repository
# root (where `raps sweep` then runs: the prior paths below resolve there):
#
#   raps data collect --task kitchen-mixed --episodes 600 --data-path data/
#   raps prior train --method spirl --dataset raps/kitchen-mixed/scripted-raw-v0 --data-path data/ --out priors/spirl-kitchen-mixed
#   raps prior train --method parrot --dataset raps/kitchen-mixed/scripted-raw-v0 --data-path data/ --out priors/parrot-kitchen-mixed
#
# The dataset is scripted primitive chains of 2-4 subtasks re-executed as raw actions (raps data), not
# D4RL's human teleoperation: see docs/results/skill-priors/READING.md once it has run.
name: skill-priors
description: >-
  RL over primitives vs SPiRL-CL vs PARROT on Kitchen slide-cabinet, microwave, kettle and hinge-cabinet,
  sparse reward, the priors learned from one kitchen-mixed dataset.
base:
  reward: sparse
grid:
  # As kitchen-single: seed first, control last, so that `--reuse` of a kitchen-single sweep run at
  # its current protocol takes the primitive trials (the same train configs; the committed one predates
  # it) and a sweep stopped part-way has compared every arm per seed. Raw actions are kitchen-single's
  # arm (add `raw` here to run them beside these).
  seed: [0, 1, 2]
  task: [kitchen-slide-cabinet, kitchen-microwave, kitchen-kettle, kitchen-hinge-cabinet]
  control: [primitives, spirl, parrot]
when:
  - if: {control: spirl}
    set: {prior: priors/spirl-kitchen-mixed}
  - if: {control: parrot}
    set: {prior: priors/parrot-kitchen-mixed}
max_failures: 1
claims:
  - claim: SPiRL is competitive with RAPS on an easier task, slide-cabinet (late success within 0.2)
    left: {control: spirl, task: kitchen-slide-cabinet}
    op: "~"
    right: {control: primitives, task: kitchen-slide-cabinet}
    tolerance: 0.2
  - claim: SPiRL is competitive with RAPS on an easier task, microwave (late success within 0.2)
    left: {control: spirl, task: kitchen-microwave}
    op: "~"
    right: {control: primitives, task: kitchen-microwave}
    tolerance: 0.2
  - claim: SPiRL is competitive with RAPS on an easier task, kettle (late success within 0.2)
    left: {control: spirl, task: kitchen-kettle}
    op: "~"
    right: {control: primitives, task: kitchen-kettle}
    tolerance: 0.2
  - claim: SPiRL fails to make progress on the more challenging task, hinge-cabinet (no success after the first update)
    metric: progress
    left: {control: spirl, task: kitchen-hinge-cabinet}
    op: "<="
    right: 0
  - claim: RAPS outperforms PARROT in late success
    left: {control: primitives}
    op: ">"
    right: {control: parrot}
  - claim: RAPS outperforms SPiRL in late success on most tasks
    left: {control: primitives}
    op: ">"
    right: {control: spirl}
scales:
  cpu:
    # As kitchen-single's cpu scale (its learner: SAC from state with self-imitation, beyond the paper;
    # 15 evaluations of 5 episodes from seeded hand offsets), every arm with the same compute, fixed as
    # env steps per arm so that a trial is the same work on every CPU (a CPU-time budget bought 2-3x fewer
    # steps on the family 23 VM than on the family 25 one): 8,000 primitive decisions, 8,000 SPiRL skills
    # (80,000 raw periods) and 11,200 PARROT periods (40 episodes) each cost about 18 CPU minutes on the
    # family 23 VM (its measured SAC rates: 6.1 decisions, 6.1 skills, 8.7 periods per CPU second after the
    # first update; docs/results/skill-priors/READING.md). Primitives passed 0.5 success on the easier
    # tasks at 4,000-7,000 decisions in kitchen-single. 36 trials, ~11 CPU-hours on that VM.
    base: {algo: sac, sac.self_imitation: 5.0, obs: state, video: false, eval_count: 15,
           eval_starts: offsets, eval_episodes: 5, checkpoint_every: 5000}
    when:
      - if: {control: primitives}
        set: {total_steps: 8000, log_every: 500}
      - if: {control: spirl}
        set: {total_steps: 8000, log_every: 280}
      - if: {control: parrot}
        set: {total_steps: 11200, log_every: 2800}
    resources: {cpus: 1}
  full:
    # From 64x64 pixels (the priors still condition on the state), SAC (RAD's setting) with the budgets
    # of kitchen-single's full SAC: 250k primitive steps, 1M raw control periods for PARROT and SPiRL
    # (100k skills of 10 periods), as its raw arm. SPiRL's SAC reads the state for its KL to the skill
    # prior from the replay buffer, so its arm learns from state (the paper's vision-based SPiRL-CL is
    # the authors' code).
    base: {algo: sac, obs: pixels, eval_every: 10000, log_every: 5000, eval_episodes: 5, checkpoint_every: 50000}
    when:
      - if: {control: primitives}
        set: {total_steps: 250000}
      - if: {control: spirl}
        set: {total_steps: 100000, eval_every: 1000, log_every: 500, obs: state}
      - if: {control: parrot}
        set: {total_steps: 1000000}
    resources: {cpus: 4, gpus: 0.5}
