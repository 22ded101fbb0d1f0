# Kitchen single tasks (appendix C.1): the seven subtasks, primitives vs raw 6-DOF end-effector deltas,
# sparse reward; at the full scale across Dreamer, SAC (RAD's pixel encoder) and PPO, as in the paper.
name: kitchen-single
description: >-
  Franka Kitchen slide-cabinet, microwave, kettle, hinge-cabinet, top-left-burner, bottom-left-burner,
  light-switch: RL over primitives vs raw actions, sparse reward.
base:
  reward: sparse
grid:
  # Trials run in grid order: seed first, so a sweep stopped part-way has compared the two action
  # spaces on every subtask for its finished seeds; control last, so each task's primitive and raw
  # runs go side by side (two at a time on a 2-core machine) and share its load.
  seed: [0, 1, 2]
  task: [kitchen-slide-cabinet, kitchen-microwave, kitchen-kettle, kitchen-hinge-cabinet,
         kitchen-top-left-burner, kitchen-bottom-left-burner, kitchen-light-switch]
  control: [primitives, raw]
max_failures: 1
claims:
  - claim: RAPS solves the Kitchen subtasks (late eval success >= 0.5 on most of them; Figs. 3 and 5)
    left: {control: primitives}
    op: ">="
    right: 0.5
  - claim: Raw actions fail on most Kitchen subtasks (late eval success < 0.5; Figs. 3 and 5)
    left: {control: raw}
    op: "<"
    right: 0.5
  - claim: Primitives beat raw actions in late success (Figs. 3 and 5)
    left: {control: primitives}
    op: ">"
    right: {control: raw}
  - claim: Primitives reach success 0.5 in fewer env steps than raw actions
    metric: env_steps_to_0.5
    left: {control: primitives}
    op: "<"
    right: {control: raw}
  - claim: The evaluation policy's unique primitives per 5-step episode fall over training (Fig. 13)
    metric: final_unique_primitives
    left: {control: primitives}
    op: "<"
    right: {control: primitives, metric: first_unique_primitives}
  - claim: Unique primitives per episode converge to about 2.7 (Fig. 13; averaged over the tasks)
    metric: final_unique_primitives
    left: {control: primitives}
    op: "~"
    tolerance: 0.5
    right: 2.69
    over: null
  - claim: move_delta_ee_pose is one of the two most used primitives (Fig. 12; mean rank over the tasks)
    metric: final_usage_rank:move_delta_ee_pose
    left: {control: primitives}
    op: "<="
    right: 2
    over: null
  - claim: angled_forward_grasp is one of the two most used primitives (Fig. 12; mean rank over the tasks)
    metric: final_usage_rank:angled_forward_grasp
    left: {control: primitives}
    op: "<="
    right: 2
    over: null
scales:
  cpu:
    # Fits a 2-core machine: 15 CPU minutes a run, two at a time (42 runs: ~5.3 h). The learner is the
    # one the Kitchen pilot chose (docs/results/kitchen/kitchen-pilot/READING.md): SAC from state with
    # self-imitation (beyond the paper), for both action spaces, evaluated as in the pilot (15
    # evaluations, one per CPU minute, of 5 episodes from seeded hand offsets), so that `--reuse` of the
    # pilot's sweep takes its seed-0 primitive runs.
    base: {algo: sac, sac.self_imitation: 5.0, obs: state, total_steps: 10000000, max_cpu_minutes: 15,
           video: false, eval_count: 15, eval_starts: offsets, eval_episodes: 5, checkpoint_every: 5000}
    when:
      - if: {control: primitives}
        set: {log_every: 500}
      - if: {control: raw}
        set: {log_every: 2800}
    resources: {cpus: 1}
  full:
    # From 64x64 pixels (PPO 84x84), the original code's budgets per algorithm and action space:
    # Dreamer 250 epochs x 40 x 30 = 300k primitive steps, 250 x 7 x 1,405 = 2.46M raw steps;
    # RAD (SAC) 250k / 1M; PPO 500k / 1M.
    base: {obs: pixels, eval_every: 10000, log_every: 5000, eval_episodes: 5, checkpoint_every: 50000}
    grid:
      algo: [dreamer, sac, ppo]
    when:
      - if: {algo: dreamer, control: primitives}
        set: {total_steps: 300000}
      - if: {algo: dreamer, control: raw}
        set: {total_steps: 2458750}
      - if: {algo: sac, control: primitives}
        set: {total_steps: 250000}
      - if: {algo: sac, control: raw}
        set: {total_steps: 1000000}
      - if: {algo: ppo, control: primitives}
        set: {total_steps: 500000}
      - if: {algo: ppo, control: raw}
        set: {total_steps: 1000000}
    resources: {cpus: 4, gpus: 0.5}
    claims:
      - claim: Primitives improve every RL algorithm (Fig. 5)
        left: {control: primitives, algo: dreamer}
        op: ">"
        right: {control: raw, algo: dreamer}
      - claim: Primitives improve SAC (Fig. 5)
        left: {control: primitives, algo: sac}
        op: ">"
        right: {control: raw, algo: sac}
      - claim: Primitives improve PPO (Fig. 5)
        left: {control: primitives, algo: ppo}
        op: ">"
        right: {control: raw, algo: ppo}
