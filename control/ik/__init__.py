"""Whole-body inverse kinematics (mink + daqp)."""

from .whole_body import IkConfig, IkResult, PreGraspIK

__all__ = ["IkConfig", "IkResult", "PreGraspIK"]
