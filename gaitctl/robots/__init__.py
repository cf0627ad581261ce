"""Robots: gait models, limits and the backends that execute them."""

from .base import Robot

__all__ = ["Robot"]
