"""commfield: communication-aware robotic field estimation.

Simulate a fading channel, learn it from a few SNR samples, predict where robots stay
connected to a fusion center, and run the switching gradient controller of
Ghaffarkhah & Mostofi that maps a field while keeping the links.
"""

from __future__ import annotations

import os

# Idle OpenMP threads sleep instead of spinning: the core's parallel regions are large,
# and spinning threads slow everything down when the cores are shared (tests, sweeps).
# Read once, when the OpenMP runtime loads with the compiled module below.
os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")

from . import (
    _core,
    baselines,  # noqa: F401  (registers the baseline strategies)
)
from .channel import (
    ChannelParams,
    ChannelTruth,
    shadowing_field,
    shadowing_fields,
    simulate_channel,
)
from .grid import Grid
from .io import read_measurements
from .model import (
    BoundWarning,
    ChannelModel,
    FitReport,
    NotFittedError,
    NuggetWarning,
    ObstacleSampleWarning,
    TaperWarning,
)
from .obstacles import Obstacles
from .record import Run, load_run
from .registry import get_strategy, register_strategy
from .scenario import Scenario
from .simulation import run
from .strategies import CommunicationAware, Oblivious, Strategy  # registers "aware", "oblivious"
from .survey import Survey, read_survey

__version__: str = _core.__version__

__all__ = [
    "BoundWarning",
    "ChannelModel",
    "ChannelParams",
    "ChannelTruth",
    "CommunicationAware",
    "FitReport",
    "Grid",
    "NotFittedError",
    "NuggetWarning",
    "Oblivious",
    "ObstacleSampleWarning",
    "Obstacles",
    "Run",
    "Scenario",
    "Strategy",
    "Survey",
    "TaperWarning",
    "__version__",
    "get_strategy",
    "load_run",
    "read_measurements",
    "read_survey",
    "register_strategy",
    "run",
    "shadowing_field",
    "shadowing_fields",
    "simulate_channel",
]
