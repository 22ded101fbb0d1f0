# The paper's skill baselines as action spaces (appendix: VICES in Figs. 3-5, NDP/DMP in Fig. 16):
# primitives vs raw actions vs VICES (variable impedance end-effector control) vs NDP-style DMPs, on
# Kitchen, where the paper compares all of them, and on Meta-World drawer-close, sparse reward.
# VICES keeps the raw horizon and period; a DMP decision spans 5 raw steps (horizon 56 / 100).
name: skill-baselines
description: >-
  RL over primitives vs raw actions vs VICES vs DMPs (NDP-style) on Kitchen microwave, slide-cabinet,
  hinge-cabinet, light-switch and Meta-World drawer-close, sparse reward.
base:
  reward: sparse
grid:
  task: [kitchen-microwave, kitchen-slide-cabinet, kitchen-hinge-cabinet, kitchen-light-switch,
         metaworld-drawer-close]
  control: [primitives, raw, vices, dmp]
  seed: [0, 1, 2]
max_failures: 1
claims:
  - claim: Primitives beat VICES in late success (Figs. 3-5)
    left: {control: primitives}
    op: ">"
    right: {control: vices}
  - claim: Primitives beat DMPs (NDP) in late success (Fig. 16)
    left: {control: primitives}
    op: ">"
    right: {control: dmp}
  - claim: Primitives reach success 0.5 in fewer env steps than VICES
    metric: env_steps_to_0.5
    left: {control: primitives}
    op: "<"
    right: {control: vices}
  - claim: Primitives reach success 0.5 sooner in wall-clock than DMPs (Fig. 16)
    metric: wall_time_to_0.5
    left: {control: primitives}
    op: "<"
    right: {control: dmp}
scales:
  cpu:
    # Fits a 2-core machine: SAC from state, 15 minutes a run, two at a time, on one Kitchen and one
    # Meta-World task (24 runs: ~3 h).
    grid:
      task: [kitchen-microwave, metaworld-drawer-close]
    base: {algo: sac, obs: state, total_steps: 10000000, max_minutes: 15, video: false,
           eval_episodes: 1, checkpoint_every: 5000}
    when:
      - if: {control: primitives}
        set: {eval_every: 500, log_every: 250}
      - if: {control: raw}
        set: {eval_every: 5000, log_every: 2800}
      - if: {control: vices}
        set: {eval_every: 5000, log_every: 2800}
      - if: {control: dmp}
        set: {eval_every: 1000, log_every: 560}
      # kitchen-microwave as in kitchen-single (the Kitchen pilot's learner, SAC with self-imitation,
      # beyond the paper; 5 evaluation episodes), so that `--reuse` its sweep takes the primitive and raw
      # trials; the VICES and DMP runs of the task get the same learner.
      - if: {task: kitchen-microwave}
        set: {sac.self_imitation: 5.0, eval_episodes: 5}
      - if: {task: kitchen-microwave, control: primitives}
        set: {eval_every: 1000, log_every: 500}
      # drawer-close as in metaworld-six (one placement, raw rows per 5 episodes), so that
      # `raps sweep --reuse docs/results/metaworld-six/sweep` takes its primitive and raw trials.
      - if: {task: metaworld-drawer-close}
        set: {task_seed: 42}
      - if: {task: metaworld-drawer-close, control: raw}
        set: {log_every: 2500}
    resources: {cpus: 1}
  full:
    # From 64x64 pixels, SAC (RAD's encoder) with the original code's raw budget (1M) for the low-level
    # modes; DMP decisions cover 5 raw steps each, so 200k of them cover the same simulated time.
    base: {algo: sac, obs: pixels, eval_every: 10000, log_every: 5000, eval_episodes: 5,
           checkpoint_every: 50000}
    when:
      - if: {control: primitives}
        set: {total_steps: 250000}
      - if: {control: raw}
        set: {total_steps: 1000000}
      - if: {control: vices}
        set: {total_steps: 1000000}
      - if: {control: dmp}
        set: {total_steps: 200000}
    resources: {cpus: 4, gpus: 0.5}
