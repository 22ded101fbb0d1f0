"""Arm protocol and adapters."""

from raps.arms.base import Arm, clip_to_workspace
from raps.arms.mocap import MocapArm, MocapArmConfig

__all__ = ["Arm", "MocapArm", "MocapArmConfig", "clip_to_workspace"]
