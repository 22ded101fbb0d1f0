import os

os.environ.setdefault("MUJOCO_GL", "egl")

# The tests run in the reproducible mode, as `raps train` does by default: its kernel pins must be in
# place before anything imports torch, which in-process `train(cfg)` calls cannot do themselves.
from raps import machine  # noqa: E402 (torch-free)

if machine.unsupported() is None:
    os.environ.update(machine.mode_environment())
