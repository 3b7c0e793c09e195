"""Run results: arrays, the resolved configuration and metrics; atomic save and load.

A run directory holds ``config.json``, ``result.npz`` and ``metrics.json``; figures are drawn
from these files, never by simulating again. Depends on numpy.
"""

from __future__ import annotations

import json
import os
import tempfile
import zipfile
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ergoprobe.errors import ConfigError, OutputError
from ergoprobe.validate import read_text

#: The paper's snapshot times of Figs. 1, diffShapes and mult_obj, seconds.
PAPER_TIMES = (0.1, 1.0, 2.0, 6.0, 11.0, 30.0)


def snapshot_times(duration: float, times: tuple[float, ...] = PAPER_TIMES, end: bool = True) -> list[float]:
    """The times a figure of a ``duration``-second run shows: those of ``times`` before the
    end, then the end itself (``end=True``, every figure and caption); with ``end=False``
    those that fit, or the end alone if none does (a window such as Fig. sine's)."""
    if not end:
        return [t for t in times if t <= duration + 1e-9] or [duration]
    return [*(t for t in times if t < duration - 1e-9), duration]


def times_text(duration: float, times: tuple[float, ...] = PAPER_TIMES) -> str:
    """:func:`snapshot_times` as text, e.g. ``"0.1, 1, 2, 6, 11 and 30 s"``."""
    ts = snapshot_times(duration, times)
    return (", ".join(f"{t:g}" for t in ts[:-1]) + " and " if len(ts) > 1 else "") + f"{ts[-1]:g} s"


#: The temporary files of :func:`atomic_write_bytes`: ``.<name>.<random>.tmp`` beside the target.
TMP_GLOB = ".*.tmp"


def _write_error(path: Path, exc: OSError) -> OutputError:
    why = exc.strerror or type(exc).__name__
    return OutputError(f"cannot write the file ({why}); the files written before are unchanged", source=str(path))


def atomic_write_bytes(path: Path, data: bytes, opener: Callable[..., Any] = os.fdopen) -> None:
    """Write ``data`` to ``path`` through a temporary file and a rename (see :func:`atomic_write`)."""
    atomic_write(path, lambda fh: fh.write(data), opener)


def atomic_write(path: Path, write: Callable[[Any], Any], opener: Callable[..., Any] = os.fdopen) -> None:
    """Call ``write(fh)`` on a temporary file beside ``path``, then rename it to ``path``
    (a large file is streamed, never held in memory whole).

    Parameters
    ----------
    path
        The target; its folder is made if needed.
    write
        Writes the content to the binary file object it is given.
    opener
        Opens the temporary file's descriptor for writing (a test injects faults here).

    Raises
    ------
    OutputError
        On any OS error (disk full, read-only, permission): one line naming the file. The
        target keeps its earlier content and the temporary file is removed.
    """
    path = Path(path)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    except OSError as exc:
        raise _write_error(path, exc) from None
    try:
        # mkstemp makes the file owner-only; give it the permissions a plain open() would
        umask = os.umask(0)
        os.umask(umask)
        os.fchmod(fd, 0o666 & ~umask)
        with opener(fd, "wb") as fh:
            write(fh)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException as exc:
        if os.path.exists(tmp):
            os.unlink(tmp)
        if isinstance(exc, OSError):
            raise _write_error(path, exc) from None
        raise


def prepare_output_dir(out: str | Path) -> Path:
    """Make the results folder ``out`` and check that it can be written, before any work;
    remove temporary files a killed earlier write left there.

    Raises
    ------
    OutputError
        ``out`` is a file (or ``/dev/null``), lies under a file, is read-only, not
        permitted, or its name is too long: one line.
    """
    out = Path(out)
    try:
        if out.exists() and not out.is_dir():
            raise OutputError("is not a directory (give a folder for the results)", source=str(out))
        out.mkdir(parents=True, exist_ok=True)
        fd, probe = tempfile.mkstemp(dir=out, prefix=".ergoprobe-write-check.", suffix=".tmp")
        os.close(fd)
        os.unlink(probe)
    except OSError as exc:
        why = exc.strerror or type(exc).__name__
        raise OutputError(f"cannot write results there ({why})", source=str(out)) from None
    for stale in out.glob(TMP_GLOB):
        try:
            stale.unlink()
        except OSError:
            pass  # another process's, or gone already
    return out


def _json_default(o: Any) -> Any:
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, np.integer | np.floating | np.bool_):
        return o.item()
    if isinstance(o, tuple):
        return list(o)
    raise TypeError(f"not JSON serialisable: {type(o)}")


def atomic_write_json(path: Path, obj: Any) -> None:
    """Atomically write ``obj`` as indented JSON (NaN and inf written as null)."""

    def clean(v: Any) -> Any:
        if isinstance(v, float) and not np.isfinite(v):
            return None
        if isinstance(v, dict):
            return {k: clean(x) for k, x in v.items()}
        if isinstance(v, list | tuple):
            return [clean(x) for x in v]
        return v

    text = json.dumps(clean(json.loads(json.dumps(obj, default=_json_default))), indent=2)
    atomic_write_bytes(Path(path), (text + "\n").encode())


def _why(exc: BaseException) -> str:
    return " ".join(str(getattr(exc, "strerror", None) or exc or type(exc).__name__).split())[:120]


def _read_json(path: Path) -> Any:
    try:
        return json.loads(read_text(path))
    except json.JSONDecodeError as exc:
        raise ConfigError(f"is not valid JSON ({exc.msg})", source=str(path), line=exc.lineno) from None
    except RecursionError:
        raise ConfigError("is nested too deeply", source=str(path)) from None


#: Bytes of an array compressed at a time by :func:`write_npz`.
NPZ_CHUNK = 2**20


def write_npz(fh: Any, arrays: dict[str, np.ndarray]) -> None:
    """``arrays`` as a compressed ``.npz`` (what :func:`numpy.savez_compressed` writes) to the
    binary file ``fh``, each array streamed by blocks of rows: no copy of a whole array is
    made, not even of a strided view (``sample_pos`` of ``x``)."""
    with zipfile.ZipFile(fh, mode="w", compression=zipfile.ZIP_DEFLATED, allowZip64=True) as zf:
        for key, value in arrays.items():
            v = np.asanyarray(value)
            with zf.open(f"{key}.npy", mode="w", force_zip64=True) as f:
                header = np.lib.format.header_data_from_array_1_0(v)
                if v.dtype.hasobject or header["fortran_order"] or v.ndim == 0:
                    np.lib.format.write_array(f, v, allow_pickle=False)
                    continue
                np.lib.format.write_array_header_1_0(f, header)
                rows = max(1, NPZ_CHUNK // max(1, v[:1].nbytes))
                for j in range(0, len(v), rows):
                    f.write(np.ascontiguousarray(v[j : j + rows]).data)


@dataclass
class RunResult:
    """Everything one run produced.

    Attributes
    ----------
    arrays : dict of numpy.ndarray
        ``t (T,)``, ``x (T, n_x)`` true states, ``u (T, n_u)``, ``y (T,)`` readings (-1 when
        dropped), ``contact (T,)`` true contact flags, ``sample_pos (T, n)`` positions the
        estimator saw, ``object_hit (T,)`` object touched (-1 for none), ``snap_t (S,)`` and
        ``snap_P (S, N_1, ..., N_n)`` posterior snapshots on the target grid, ``snap_gamma
        (S,)``, ``snap_iou (S,)``, ``snap_level (S,)`` posterior level of the estimated solid,
        ``est_P`` final posterior on the evaluation grid, ``est_level`` its level, ``est_mask``
        the final estimated solid, ``surface_X (C, n)`` contact readings taken while the probe
        was stopped (on a surface),
        ``ergodic (S,)`` ergodic metric at the snapshots, ``est_ms`` / ``est_t`` estimator update
        wall times and their simulation times, ``ctrl_ms`` / ``step_ms`` controller and whole-step wall times,
        ``train_X (M, n)``, ``train_y (M,)`` every sample the estimator received (readings
        and blocked-motion samples), in order. ``sample_pos`` and ``y`` follow the first
        sensing point; a world with ``k > 1`` points adds ``points_all (T, k, n)`` and
        ``labels_all (T, k)``, and the sample counts cover every point.
    config : dict
        Resolved configuration, including the scene mapping under ``"scene"``.
    metrics : dict
        See :func:`ergoprobe.sim.compute_metrics`.
    """

    arrays: dict[str, np.ndarray]
    config: dict[str, Any]
    metrics: dict[str, Any] = field(default_factory=dict)

    def save(self, out_dir: str | Path) -> Path:
        """Write ``config.json``, ``result.npz`` and ``metrics.json`` atomically."""
        out = prepare_output_dir(out_dir)
        atomic_write(out / "result.npz", lambda fh: write_npz(fh, self.arrays))
        atomic_write_json(out / "config.json", self.config)
        atomic_write_json(out / "metrics.json", self.metrics)
        return out

    @classmethod
    def load(cls, run_dir: str | Path) -> RunResult:
        """Read a run directory written by :meth:`save`."""
        d = Path(run_dir)
        try:
            with np.load(d / "result.npz") as z:
                arrays = {k: z[k] for k in z.files}
        except (OSError, ValueError, EOFError, zipfile.BadZipFile) as exc:
            raise ConfigError(f"cannot read the run's arrays ({_why(exc)})", source=str(d / "result.npz")) from None
        config = _read_json(d / "config.json")
        metrics = _read_json(d / "metrics.json") if (d / "metrics.json").exists() else {}
        if not isinstance(config, dict) or not ("log" in config or isinstance(config.get("scene"), dict)):
            raise ConfigError("is not a run's configuration (a mapping with 'scene')", source=str(d / "config.json"))
        return cls(arrays, config, metrics if isinstance(metrics, dict) else {})

    def plot(self, path: str | Path | None = None):
        """Draw the Fig. 1-style summary (see :func:`ergoprobe.plot.summary.plot_summary`)."""
        from ergoprobe.plot.summary import plot_summary

        return plot_summary(self, path)
