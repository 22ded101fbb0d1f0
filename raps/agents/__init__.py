"""The learners, between the run layer and `raps.train`: `config` (TrainConfig, Derived; torch-free),
`common` (the config's envs, exploring starts, the run recorder a trainer is given), `sb3/` (SAC, PPO)
and `dreamer/`. They import `raps.runs` and the library, never `raps.train`."""
