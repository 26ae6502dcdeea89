format_version: 2
name: haptic_sphere_cloth
variant: haptic
weights: weights.npz
frame: canonical
frame_description: e1 = unit target offset (the force's direction at zero offset), e2 = unit part of the
  force orthogonal to e1 (zero where undefined); the MLP reads (offset.e1, force.e1, force.e2) and returns
  the velocity along e1 and e2, sign-averaged over e2 and with the output at zero input subtracted (models/policy.py)
architecture:
  observation_size: 6
  action_size: 3
  network_inputs: 3
  hidden_sizes:
  - 32
  - 32
  activation: tanh
  network_outputs: 2
  output: 'linear: the mean of a diagonal Gaussian in world axes (log_std also stored, unused)'
observation:
  layout:
  - target_x - x [m]
  - target_y - y [m]
  - target_z - z [m]
  - force_x [-]
  - force_y [-]
  - force_z [-]
  force: (d / r) n in the funnel; f / F_max on a limb
  scaling: 'none: the network reads the observation as is'
action_bound: 1.0
action_clipping: the norm to bound
time_step: 0.1
sphere_radius: 0.2
limb_transfer: 'act() works in funnel units (sphere radius 0.2 m, velocities in funnel m/s). On a limb
  with length_scale = limb metres per funnel metre (e.g. sensor radius / sphere_radius): divide the position
  part of the observation (target - x) by length_scale, feed the force part as f / F_max, and multiply
  the returned velocity by length_scale. With a sensor radius of 0.04-0.06 m (length_scale 0.2-0.3) and
  a guide target 0.05-0.15 m ahead (0.17-0.75 funnel m, farther than the success distance), the policy
  runs near its bound of 1 funnel m/s, i.e. 0.2-0.3 m/s on the limb. The policy is a velocity field: it
  may be queried at a finer control step (e.g. the 0.01 s cloth frame) than the 0.1 s funnel step.'
task:
  sphere_radius: 0.2
  action_bound: 1.0
  time_step: 0.1
  success_distance: 0.1
  deep_penetration_ratio: 0.5
  success_bonus: 5.0
  deep_penetration_penalty: 10.0
  max_episode_steps: 1000
  start_half_width: 0.5
  reference_step_length: 0.1
  force_penalty_weight: 0.0
  terminate_on_deep_penetration: true
  trailing_fraction: 0.25
  trailing_duration: 1.2
  trailing_min_wall_speed: 0.1
  trailing_max_wall_speed: 1.0
  trailing_max_start_force: 0.5
funnel:
  shape: frustum wall, throat ring centred on the target, axis through it
  curriculum:
    shallow:
      throat_radius: 0.45
      mouth_radius: 0.55
      length: 0.2
    wide:
      throat_radius: 0.3
      mouth_radius: 1.0
      length: 1.0
    ramp_fraction_of_iterations: 0.4
  trailing_episodes: 'target = the sphere''s own position before every step; the sphere starts in contact,
    the wall translates towards it (training/funnel_env.py; parameters under task: trailing_*)'
  trailing_slots: 25
library_versions:
  python: 3.11.7
  numpy: 2.4.6
  torch: 2.13.0+cpu
  gymnasium: 1.4.0
  stable_baselines3: 2.9.2
  sb3_contrib: 2.9.2
started_from:
  policy: haptic_sphere
  policy_seed: 0
  weights_sha256: 52dd7b0756449cef4455c35f095f19c4db94be7770a52ca2ad8397974c101ab5
  funnel_training:
    algorithm: TRPO (sb3-contrib)
    iterations: 500
    steps_per_iteration: 4000
    parallel_envs: 100
    seed: 0
    frame: canonical
    gamma: 0.99
    gae_lambda: 0.95
    target_kl: 0.01
    critic_batch_size: 1000
    n_critic_updates: 10
    critic_learning_rate: 0.001
    wall_seconds: 1514.4
    torch_threads: 1
    source:
      commit: 50b9c9db390c6056e2e1e2015a48c66e4d07b28b
      dirty: false
      note: commit of branch trailing before its rebase onto main; landed as de6745f, whose only other
        training/ change is main's trpo_learner refactor (05e0028, the same TRPO arguments); train.py
        --test gives bit-identical weights from both
    host: vm
  library_versions:
    python: 3.11.7
    numpy: 2.4.6
    torch: 2.13.0+cpu
    gymnasium: 1.4.0
    stable_baselines3: 2.9.2
    sb3_contrib: 2.9.2
cloth_finetuning:
  algorithm: TRPO (sb3-contrib)
  environment: clothnav/Dressing-v0 (action_mode leading, observation_mode funnel)
  task: tube
  scenario_text: ''
  policy_seed: 0
  seed: 0
  workers: 2
  iterations: 1000
  budget_minutes: 60.0
  steps_per_iteration: 4000
  frictions:
  - 0.0
  - 0.04
  - 0.08
  - 0.12
  - 0.16
  - 0.2
  - 0.24
  - 0.28
  - 0.32
  - 0.36
  - 0.4
  - 0.44
  - 0.48
  - 0.52
  - 0.56
  - 0.6
  - 0.64
  - 0.68
  - 0.72
  - 0.76
  - 0.8
  - 0.84
  - 0.88
  - 0.92
  - 0.96
  - 1.0
  gamma: 0.99
  gae_lambda: 0.95
  target_kl: 0.01
  critic_batch_size: 1000
  n_critic_updates: 10
  learning_rate: 0.001
  f_max:
    value: 4.966947548028541
    source: probe:7e0301a81cf2004884586a5a
  iterations_done: 177
  timesteps: 708000
  wall_seconds: 3579.6
  torch_threads: 1
  runs:
  - from_iteration: 0
    commit: 5cd70d74089cc8a6d6a0318299ba9c2722e75507
    dirty: false
    host: vm
