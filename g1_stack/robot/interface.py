"""The robot interface every backend implements (in-process MuJoCo, DDS sim server, real G1)."""

from __future__ import annotations

from typing import Protocol, runtime_checkable

from models.g1.messages import LowCmd, LowState


@runtime_checkable
class Robot(Protocol):
    """A G1 seen through Unitree's low-level contract.

    ``write`` hands the motor drivers a command that they hold until the next one;
    ``read`` returns the latest state; ``advance`` lets ``dt_s`` of robot time pass (the
    simulator steps physics, a real robot's backend waits on the wall clock).
    """

    def read(self) -> LowState: ...

    def write(self, cmd: LowCmd) -> None: ...

    def advance(self, dt_s: float) -> None: ...

    @property
    def time_s(self) -> float: ...
