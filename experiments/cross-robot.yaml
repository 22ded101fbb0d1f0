# Cross-robot transfer (appendix A): a policy over primitives trained on the xArm 7 (robosuite Door)
# evaluated zero-shot on other arms (the paper: xArm 6, 100%; robosuite 1.5 has no xArm 6).
name: cross-robot
description: >-
  robosuite Door: train over primitives on XArm7, then evaluate the final policy on every other arm,
  20 episodes each from held-out initial states (task seed 1000).
base:
  task: robosuite-door
  robot: XArm7
  control: primitives
  reward: sparse
grid:
  seed: [0]
evaluations:
  - {name: on-xarm7, robot: XArm7, episodes: 20, seed: 1000}
  - {name: on-ur5e, robot: UR5e, episodes: 20, seed: 1000}
  - {name: on-panda, robot: Panda, episodes: 20, seed: 1000}
  - {name: on-sawyer, robot: Sawyer, episodes: 20, seed: 1000}
  - {name: on-iiwa, robot: IIWA, episodes: 20, seed: 1000}
  - {name: on-jaco, robot: Jaco, episodes: 20, seed: 1000}
  - {name: on-kinova3, robot: Kinova3, episodes: 20, seed: 1000}
max_failures: 1
claims:
  - claim: The policy solves Door on the arm it was trained on
    metric: on-xarm7_success
    left: {}
    op: ">="
    right: 0.9
  - claim: Zero-shot on a different arm, the policy still opens the door (paper 100% on xArm 6; here UR5e)
    metric: on-ur5e_success
    left: {}
    op: ">="
    right: 0.9
scales:
  cpu:
    # RL on Door did not fit a 2-core CPU under robosuite's controller (README, known limits; with the
    # lean OSC, cross-robot-rl.yaml runs RL on it): this cpu scale clones the scripted
    # XArm7 solution instead (300 demonstrations from offset starts, 5,000 behaviour-cloning steps, no
    # RL update; docs/reproduction.md), which tests the transfer pipeline, not learning (~15 min).
    base: {algo: sac, obs: state, total_steps: 5, sac.learning_starts: 100, sac.demos: 300,
           sac.demo_start_noise: 0.3, sac.bc_steps: 5000, video: false}
    resources: {cpus: 1}
  full:
    # Dreamer from 64x64 pixels, the robosuite budget of the original code (1.2M primitive steps).
    base: {algo: dreamer, obs: pixels, total_steps: 1200000, eval_every: 10000, log_every: 5000,
           eval_episodes: 5, checkpoint_every: 50000}
    grid:
      seed: [0, 1, 2]
    resources: {cpus: 4, gpus: 0.5}
