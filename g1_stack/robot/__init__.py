"""The robot interface (``Robot``: LowCmd in, LowState out) and its backends; the messages are
``models.g1.messages``."""

from .interface import Robot

__all__ = ["Robot"]
