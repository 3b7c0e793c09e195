"""ergoprobe: active tactile shape estimation with ergodic control and binary contact.

Implements Abraham et al., "Ergodic Exploration using Binary Sensing for Non-Parametric
Shape Estimation", RA-L 2017: the binary contact model, the Fourier ergodic metric, eSAC on
control-affine dynamics, and the SVM + Platt shape estimate whose posterior is the target.
"""

__version__ = "0.1.0"

from ergoprobe.basis import FourierBasis
from ergoprobe.config import EstimatorConfig, RunConfig, load_config
from ergoprobe.control import ESAC, GEER, SMC, BaselineConfig, ESACConfig, Lawnmower, Observation, RandomWaypoints
from ergoprobe.dynamics import DoubleIntegrator, SingleIntegrator
from ergoprobe.ergodic import ErgodicMemory, ergodic_metric
from ergoprobe.errors import ConfigError
from ergoprobe.estimate import FastSVM, PaperSVM
from ergoprobe.explorer import Estimate, Explorer
from ergoprobe.grid import Grid
from ergoprobe.record import RunResult
from ergoprobe.recorder import Recorder
from ergoprobe.registry import register_controller, register_estimator, register_world
from ergoprobe.sim import build, simulate
from ergoprobe.world import BUILTIN_SCENES, Scene, load_scene
from ergoprobe.worlds import PointProbe, Reading, ReplayWorld, World

__all__ = [
    "BUILTIN_SCENES",
    "ESAC",
    "GEER",
    "SMC",
    "BaselineConfig",
    "ConfigError",
    "DoubleIntegrator",
    "ESACConfig",
    "ErgodicMemory",
    "Estimate",
    "EstimatorConfig",
    "Explorer",
    "FastSVM",
    "FourierBasis",
    "Grid",
    "Lawnmower",
    "Observation",
    "PaperSVM",
    "PointProbe",
    "RandomWaypoints",
    "Reading",
    "Recorder",
    "ReplayWorld",
    "RunConfig",
    "RunResult",
    "Scene",
    "SingleIntegrator",
    "World",
    "__version__",
    "build",
    "ergodic_metric",
    "load_config",
    "load_scene",
    "register_controller",
    "register_estimator",
    "register_world",
    "simulate",
]
