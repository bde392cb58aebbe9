"""The phases tasks are made of: ``Walk`` (commands or a path), ``Navigate`` (the planner in the loop), ``Approach``
(the pre-grasp stance), ``Reach`` (the whole-body reach); ``Walker`` is the walking controller they share,
``LocoWalker`` the robot's own loco controller in its place (high-level mode)."""

from .approach import Approach, StanceApproach
from .navigate import Navigate, VisionNavigator
from .reach import Reach
from .walk import Walk
from .walker import LocoWalker, Walker

__all__ = ["Approach", "Navigate", "Reach", "StanceApproach", "VisionNavigator", "Walk", "Walker", "LocoWalker"]
