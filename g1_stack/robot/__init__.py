"""The one robot contract (LowCmd -> Robot -> LowState) and its backends."""

from .interface import Robot
from .messages import IMUState, LowCmd, LowState, MotorCmds, MotorStates

__all__ = ["Robot", "IMUState", "LowCmd", "LowState", "MotorCmds", "MotorStates"]
