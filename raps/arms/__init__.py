"""Arm protocol and adapters."""

from raps.arms.base import Arm
from raps.arms.mocap import MocapArm, MocapArmConfig

__all__ = ["Arm", "MocapArm", "MocapArmConfig"]
