"""What every experiment of ``ergoprobe reproduce`` is given: the output folder, the mode
(full or ``--quick``), the run length and number of seeds, the worker count and the base run
configuration. Depends on :mod:`ergoprobe.config`.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from ergoprobe.config import RunConfig
from ergoprobe.errors import ConfigError
from ergoprobe.executor import ExecutorConfig, available_cores, check_scheduler

#: Paper's run length (Fig. 1, Fig. diffShapes, Fig. mult_obj) and seeds per sweep.
FULL_DURATION = 30.0
FULL_SEEDS = 10
#: ``--quick``: short runs, few seeds (numbers not comparable with the paper's).
QUICK_DURATION = 10.0
QUICK_SEEDS = 3


@dataclass(frozen=True)
class ExperimentConfig:
    """Settings shared by all experiments.

    Attributes
    ----------
    out
        Output folder: figures, tables and ``report.md`` at the top, one folder per run
        under ``runs/``, each experiment's numbers under ``results/``.
    quick
        Short runs and few seeds (``QUICK_DURATION``, ``QUICK_SEEDS``).
    duration
        Overrides the run length of every run, seconds.
    seeds
        Overrides the number of seeds of every sweep.
    jobs
        Worker processes for the runs; ``None`` uses every core.
    scheduler
        Dask scheduler for the runs (``tcp://HOST:PORT`` or ``local:N``) instead of local
        processes; see :class:`ergoprobe.executor.ExecutorConfig`.
    base
        Run configuration every run starts from (the experiments change the duration,
        snapshot period, noise and start).
    command
        The command line that produced the results (written into the report).
    verbose
        Print one line per finished run.
    """

    out: Path = Path("reproduce-out")
    quick: bool = False
    duration: float | None = None
    seeds: int | None = None
    jobs: int | None = None
    scheduler: str | None = None
    base: RunConfig = field(default_factory=RunConfig)
    command: str = ""
    verbose: bool = True

    def __post_init__(self) -> None:
        object.__setattr__(self, "out", Path(self.out))
        if self.duration is not None and not self.duration > 0:
            raise ConfigError(f"must be positive, got {self.duration}", key="duration")
        if self.seeds is not None and (isinstance(self.seeds, bool) or int(self.seeds) != self.seeds or self.seeds < 1):
            raise ConfigError(f"must be a whole number >= 1, got {self.seeds}", key="seeds")
        if self.jobs is not None and (isinstance(self.jobs, bool) or int(self.jobs) != self.jobs or self.jobs < 1):
            raise ConfigError(f"must be a whole number >= 1, got {self.jobs}", key="jobs")
        if self.scheduler is not None:
            check_scheduler(self.scheduler)

    @property
    def run_duration(self) -> float:
        """Length of the runs, seconds (30 s as in the paper, 10 s with ``quick``)."""
        if self.duration is not None:
            return float(self.duration)
        return QUICK_DURATION if self.quick else FULL_DURATION

    @property
    def n_seeds(self) -> int:
        """Seeds per sweep (10, or 3 with ``quick``)."""
        if self.seeds is not None:
            return int(self.seeds)
        return QUICK_SEEDS if self.quick else FULL_SEEDS

    @property
    def n_jobs(self) -> int:
        """Worker processes."""
        return int(self.jobs) if self.jobs is not None else available_cores()

    @property
    def executor(self) -> ExecutorConfig:
        """Where the runs are simulated."""
        return ExecutorConfig(jobs=self.n_jobs, scheduler=self.scheduler)

    @property
    def mode(self) -> str:
        """``"full"``, ``"quick"`` or ``"custom"`` (durations, seeds or the run configuration changed)."""
        if self.duration is not None or self.seeds is not None or self.base != RunConfig():
            return "custom"
        return "quick" if self.quick else "full"

    @property
    def runs_dir(self) -> Path:
        """Where the runs are saved."""
        return self.out / "runs"

    @property
    def results_dir(self) -> Path:
        """Where each experiment's numbers are saved."""
        return self.out / "results"
