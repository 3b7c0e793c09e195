"""``report.md``: every figure with its caption, the table "claim / paper / ours / holds?",
the command and version, and notes. Built from the saved ``results/<name>.json`` of every
experiment present, so that running one experiment again updates the report without
running the others. Depends on the standard library only.
"""

from __future__ import annotations

import json
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

from ergoprobe.record import atomic_write_bytes

GENERAL_NOTES = (
    "These are simulations of the paper's setting (unit workspace, double-integrator probe, 100 Hz binary "
    "contact), not the Baxter robot. The paper gives no seeds, start positions or repetitions; we report the "
    "paper's start for the figures and medians over random starts for the numbers.",
    "Our loop differs from the paper where the paper is silent (see docs/design.md, 'What the loop does'): the probe "
    "cannot enter an object (partially elastic contact), a stopped step adds a contact sample just ahead of the "
    "probe, the estimated solid has its enclosed holes filled, the target density keeps the posterior on the "
    "reachable side and in a thin band inside the estimate, divides it by 1 + rho / 10 where rho counts the "
    "contacts within a kernel width (surface touched often yields to surface not touched yet) and mixes in "
    "15 % uniform density (10 % in 3D), the actuator limit is |u| <= 6 "
    "(the paper gives none), and the default estimator is a bounded-cost SVM + Platt fit instead of "
    "scikit-learn's SVC refitted on every sample.",
    "A run is the same bit for bit for the same seed and the same number of BLAS threads; reproduce simulates "
    "on one thread per run, so `ergoprobe run` (threaded BLAS) can differ after some seconds from the same run "
    "here (differences of 1e-17 grow in the closed loop), which changes the final metrics in the second or third "
    "digit.",
    "Every 'holds?' is the test in the 'test' column applied to the measured value; the thresholds where the paper "
    "gives no number (resemblance, settling, shares) are ours and are stated in the test.",
)


def _esc(text: Any) -> str:
    return str(text).replace("|", "\\|").replace("\n", " ")


def _fmt_value(v: Any) -> str:
    if v is None:
        return "n/a"
    v = float(v)
    if v != v:
        return "nan"
    if v in (float("inf"), float("-inf")):
        return str(v)
    return f"{v:.4g}"


def claims_table(results: Iterable[Mapping[str, Any]]) -> tuple[str, int, int]:
    """The Markdown claims table, with the number of claims that hold and in all."""
    rows = [
        "| claim | paper | ours | value | test | holds? |",
        "|---|---|---|---|---|---|",
    ]
    n = n_hold = 0
    for r in results:
        for c in r.get("claims", []):
            n += 1
            n_hold += bool(c["holds"])
            rows.append(
                f"| {_esc(c['claim'])} | {_esc(c['paper'])} | {_esc(c['ours'])} | {_fmt_value(c['value'])} | "
                f"{_esc(c['test'])} | {'**yes**' if c['holds'] else '**no**'} |"
            )
    return "\n".join(rows), n_hold, n


def failing_reasons(results: Iterable[Mapping[str, Any]]) -> str:
    """The list "why the failing claims fail": each failing claim with its ``why``.

    Results saved before claims carried a ``why`` render with ``"not diagnosed"``.
    """
    rows = []
    for r in results:
        for c in r.get("claims", []):
            if not c["holds"]:
                why = str(c.get("why") or "").strip() or "not diagnosed"
                rows.append(f"- **{_esc(c['claim'])}** (`{r.get('name', '?')}`): {_esc(why)}")
    return "\n".join(rows)


def _where(header: dict[str, Any]) -> str:
    """Where the runs went: ``N worker processes`` or the Dask scheduler."""
    if header.get("scheduler"):
        return f"runs on the Dask scheduler {header['scheduler']}"
    return f"{header['jobs']} worker processes"


def write_report(out: Path, results: list[Mapping[str, Any]], header: Mapping[str, Any]) -> Path:
    """Write ``out/report.md``.

    Parameters
    ----------
    out
        The output folder (figures are linked relative to it).
    results
        Each experiment's result mapping in report order (``name``, ``title``, ``files``,
        ``claims``, ``notes``, ``command``, ``mode``, ``wall_s``).
    header
        ``version``, ``command``, ``mode``, ``run_duration``, ``n_seeds``, ``jobs``,
        ``wall_s`` of the command that writes the report.
    """
    table, n_hold, n = claims_table(results)
    lines = [
        "# ergoprobe reproduce: Abraham et al., RA-L 2017",
        "",
        f"- ergoprobe {header['version']}",
        f"- command: `{header['command']}`",
        f"- mode: {header['mode']} ({header['run_duration']:g} s runs, {header['n_seeds']} seeds per sweep), "
        f"{_where(header)}, wall time {header['wall_s']:.0f} s",
    ]
    if "runs" in header:
        r = header["runs"]
        lines.append(
            f"- runs: {r['simulated']} simulated by this command, {r['reused']} reused from an earlier one; "
            f"their simulations took {header.get('sim_wall_s', float('nan')):.0f} s in all (sum over runs)"
        )
    others = [r for r in results if r.get("command") != header["command"]]
    for r in others:
        lines.append(
            f"- `{r['name']}` is from an earlier command: `{r.get('command', '?')}` (mode {r.get('mode', '?')})"
        )
    if header.get("config_changes"):
        lines.append(f"- run configuration, where it differs from the defaults: {', '.join(header['config_changes'])}")
    if header["mode"] == "quick":
        lines += ["", "**Not the full run**: short runs, few seeds; the numbers are not comparable with the paper's."]
    elif header["mode"] != "full":
        lines += ["", "**Not the full run**: the run length, the seeds per sweep or the run configuration differ."]
    lines += ["", "## Claims", "", f"{n_hold} of {n} claims hold.", "", table, ""]
    if n_hold < n:
        lines += [
            "### Why the failing claims fail",
            "",
            "'loop differs': our loop behaves unlike the paper's; 'test': the test cannot see what the paper shows.",
            "",
            failing_reasons(results),
            "",
        ]
    lines += ["## Figures and tables", ""]
    for r in results:
        lines += [f"### {r['title']} (`{r['name']}`)", ""]
        for f in r.get("files", []):
            p = str(f["path"])
            if p.endswith(".png"):
                lines += [f"![{_esc(r['title'])}]({p})", "", f"*{f['caption']}*", ""]
            elif p.endswith(".md") and (out / p).exists():
                lines += [(out / p).read_text().strip(), "", f"*{f['caption']}* (`{p}`)", ""]
            else:
                lines += [f"- [{p}]({p}): {f['caption']}", ""]
    lines += ["## Notes", ""]
    lines += [f"- {t}" for t in GENERAL_NOTES]
    for r in results:
        lines += [f"- `{r['name']}`: {t}" for t in r.get("notes", [])]
    lines.append("")
    path = out / "report.md"
    atomic_write_bytes(path, "\n".join(lines).encode())
    return path


def load_results(results_dir: Path, names: Iterable[str]) -> list[dict[str, Any]]:
    """The saved results of ``names`` that exist, in that order."""
    out = []
    for name in names:
        f = results_dir / f"{name}.json"
        if f.exists():
            out.append(json.loads(f.read_text()))
    return out
