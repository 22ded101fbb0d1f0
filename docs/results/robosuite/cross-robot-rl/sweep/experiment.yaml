# Cross-robot transfer learned by RL (appendix A, issue 30): SAC over primitives from state on the XArm7
# (robosuite Door) and on the Panda (robosuite Lift), each final policy then evaluated zero-shot on all
# seven arms, 20 episodes each from held-out placements (task seed 1000). The paper trained from pixels
# and transferred xArm 7 -> xArm 6 (100%); robosuite 1.5 has no xArm 6. `cross-robot.yaml` clones the
# scripted solution instead (the pipeline without learning); this file learns the policy by RL, started
# from the scripted solution on the training arm: plain sparse-reward SAC never met the reward in the
# robosuite grid's budgets (docs/results/robosuite/READING.md), so at the cpu scale SAC starts from 300
# scripted episodes in its buffer (hand starts moved by up to 0.3 m), an actor cloned from the successful
# ones, a small fixed entropy temperature (0.001: at SAC's 0.1 the entropy bonus of the saturated clone
# dominates its soft values and the first updates undo it) and self-imitation (weight 10), the setting
# that kept and improved the clone on the XArm7 Door probe (READING.md).
name: cross-robot-rl
description: >-
  robosuite Door on XArm7 and Lift on Panda: RL over primitives from state (from scripted
  demonstrations at the cpu scale), then the final policy on every arm zero-shot.
base:
  control: primitives
  reward: sparse
grid:
  task: [robosuite-door, robosuite-lift]
  seed: [0, 1, 2]
when:
  - if: {task: robosuite-door}
    set: {robot: XArm7}
  - if: {task: robosuite-lift}
    set: {robot: Panda}
evaluations:
  - {name: on-panda, robot: Panda, episodes: 20, seed: 1000}
  - {name: on-xarm7, robot: XArm7, episodes: 20, seed: 1000}
  - {name: on-sawyer, robot: Sawyer, episodes: 20, seed: 1000}
  - {name: on-ur5e, robot: UR5e, episodes: 20, seed: 1000}
  - {name: on-iiwa, robot: IIWA, episodes: 20, seed: 1000}
  - {name: on-jaco, robot: Jaco, episodes: 20, seed: 1000}
  - {name: on-kinova3, robot: Kinova3, episodes: 20, seed: 1000}
max_failures: 1
claims:
  - claim: The Door policy trained on XArm7 opens the door zero-shot on the UR5e (the paper's xArm 7 -> xArm 6, 100%)
    metric: on-ur5e_success
    left: {task: robosuite-door}
    op: ">="
    right: 0.5
  - claim: Zero-shot on the UR5e, the Door policy succeeds as often as on the XArm7 it was trained on (within 0.2)
    left: {task: robosuite-door, metric: on-ur5e_success}
    op: "~"
    right: {task: robosuite-door, metric: on-xarm7_success}
    tolerance: 0.2
  - claim: The Lift policy trained on the Panda lifts the cube zero-shot on the Sawyer
    metric: on-sawyer_success
    left: {task: robosuite-lift}
    op: ">="
    right: 0.5
scales:
  cpu:
    # SAC from state, each run 30 CPU minutes of the family 23 VM (AMD EPYC, Zen 1), fixed as env steps
    # so that a run is the same work on every CPU kind (rates in robosuite.yaml's cpu scale: Lift on the
    # Panda 3.85 decisions per CPU second after the first update; Door 2.63 on the Panda, and the XArm7's
    # primitives cost ~15% more simulation): Door on the XArm7 4,000 decisions, Lift on the Panda 7,000;
    # 500 random decisions before the first update. Two at a time (6 runs: ~3 CPU-hours, plus 7 x 20
    # evaluation episodes per run after training). 15 evaluations during training, 2 episodes each, from
    # seeded hand offsets. Demonstrations and cloning cost ~6 CPU minutes a run on top (XArm7 Door: 290 s
    # for the 300 episodes, 85 s for the cloning).
    base: {algo: sac, obs: state, sac.learning_starts: 500, video: false, eval_count: 15,
           eval_starts: offsets, eval_episodes: 2, checkpoint_every: 1000, log_every: 100,
           sac.demos: 300, sac.demo_start_noise: 0.3, sac.bc_steps: 5000, sac.ent_coef: "0.001",
           sac.self_imitation: 10.0}
    when:
      - if: {task: robosuite-door}
        set: {total_steps: 4000}
      - if: {task: robosuite-lift}
        set: {total_steps: 7000}
    resources: {cpus: 1}
  full:
    # Dreamer from 64x64 pixels, the robosuite budget of the original code (1.2M primitive steps).
    base: {algo: dreamer, obs: pixels, total_steps: 1200000, eval_every: 10000, log_every: 5000,
           eval_episodes: 5, checkpoint_every: 50000}
    resources: {cpus: 4, gpus: 0.5}
