"""commfield: communication-aware robotic field estimation.

Simulate a fading channel, learn it from a few SNR samples, predict where robots stay
connected to a fusion center, and run the switching gradient controller of
Ghaffarkhah & Mostofi that maps a field while keeping the links.
"""

from __future__ import annotations

from . import _core
from .channel import ChannelParams, ChannelTruth, shadowing_field, simulate_channel
from .grid import Grid
from .model import BoundWarning, ChannelModel, FitReport, NuggetWarning, TaperWarning

__version__: str = _core.__version__

__all__ = [
    "BoundWarning",
    "ChannelModel",
    "ChannelParams",
    "ChannelTruth",
    "FitReport",
    "Grid",
    "NuggetWarning",
    "TaperWarning",
    "__version__",
    "shadowing_field",
    "simulate_channel",
]
