"""`raps report SWEEP_DIR SWEEP_DIR ... --out DIR`: one report over several sweeps of one study (e.g. the
Kitchen pilot, single tasks, multi-task and ablations), for a reader who compares it with a paper claim
by claim.

Each sweep gets its own full report in `DIR/<name>/` (figures, REPORT.md, summary.csv, a READING.md
there embedded as usual, and with `--archive` its archive in `DIR/<name>/sweep/`). `DIR/REPORT.md`
gathers them: the hand-written `DIR/READING.md`, a table of the sweeps, every sweep's claims in one
table, every sweep's summary, the figures (linked from the sub-directories) and the commands.
`DIR/summary.csv` is the sweeps' summary tables stacked, with an `experiment` column first."""

from __future__ import annotations

import csv
from pathlib import Path

from raps.sweep import results as tables
from raps.sweep import stats
from raps.sweep.report import (
    CLAIM_COLUMNS,
    CLAIMS_NOTE,
    READING,
    _experiment,
    claim_rows,
    evaluations_table,
    md_table,
    reading_section,
    summary_table,
    write_report_with_figures,
)

SUMMARY = "summary.csv"


def _name(directory: Path) -> str:
    sweep, _ = tables.load_records(directory)
    return sweep["name"]


def _stacked_summary(parts: list[tuple[str, Path]], path: Path) -> None:
    """The sweeps' summary.csv files as one table, `experiment` first, columns in order of appearance."""
    columns, rows = ["experiment"], []
    for name, summary in parts:
        if not summary.is_file():
            continue
        with open(summary, newline="") as f:
            reader = csv.DictReader(f)
            columns += [c for c in reader.fieldnames or [] if c not in columns]
            rows += [{"experiment": name, **row} for row in reader]
    with open(path, "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=columns, restval="")
        writer.writeheader()
        writer.writerows(rows)


def write_combined_report(
    directories: list[Path], out: Path, archive: bool = False, late_fraction: float | None = None
) -> Path:
    """Reports of several sweeps in `out/<name>/` and their combined REPORT.md and summary.csv in `out`;
    returns the combined REPORT.md. With `archive`, each sweep is archived to `out/<name>/sweep` first
    and reported from there."""
    directories, out = [Path(d) for d in directories], Path(out)
    names = [_name(d) for d in directories]  # a directory that is not a sweep fails here, before writing
    repeated = sorted({n for n in names if names.count(n) > 1})
    if repeated:
        raise ValueError(
            f"several sweep directories are of the same experiment ({', '.join(repeated)}); "
            "give each experiment once"
        )
    if out.resolve() in {d.resolve() for d in directories}:
        raise ValueError(f"--out {out} is one of the sweep directories; write the report elsewhere")
    out.mkdir(parents=True, exist_ok=True)
    sweeps_rows, claims, summaries, figures, commands, stacked = [], [], [], [], [], []
    for name, directory in zip(names, directories):
        sub = out / name
        if archive:
            from raps.sweep.archive import archive_sweep

            directory = archive_sweep(directory, sub)
        _, drawn = write_report_with_figures(directory, sub, late_fraction)
        sweep, records = tables.load_records(directory)
        counts = {s: sum(r.status == s for r in records) for s in ("done", "failed")}
        experiment, _ = _experiment(directory, sweep)  # sweep.json does not keep the description
        description = " ".join(experiment.description.split()) if experiment else ""
        sweeps_rows.append(
            [
                f"[{name}]({name}/REPORT.md)",
                sweep["scale"],
                description,
                f"{counts['done']}/{len(records)}",
                counts["failed"],
            ]
        )
        rows, problem = claim_rows(directory, sweep, records, late_fraction)
        claims += [[name, *row] for row in rows] or [[name, problem, "", "", "", ""]]
        summaries += [f"### {name}", "", *summary_table(sweep, records, late_fraction), ""]
        summaries += evaluations_table(sweep, records)
        figures += [f"### {name}", ""] + [f"![{name}: {p.stem}]({name}/{p.name})" for p in drawn] + [""]
        commands += [
            f"- {name}: "
            + "; ".join(f"`{inv.get('command') or '(programmatic)'}`" for inv in sweep.get("invocations", []))
            + f" (every trial's command, and the exact one of each finished trial: [{name}/REPORT.md]"
            f"({name}/REPORT.md#commands))"
        ]
        stacked.append((name, sub / SUMMARY))
    _stacked_summary(stacked, out / SUMMARY)
    lines = [f"# Report: {', '.join(names)}", ""]
    lines += reading_section(out)
    lines += ["## Sweeps", "", *md_table(["sweep", "scale", "what", "trials done", "failed"], sweeps_rows)]
    lines += ["", f"Each sweep's full report is in its directory, with its {READING} if it has one.", ""]
    lines += ["## Claims", "", CLAIMS_NOTE.format(reps=stats.REPS), ""]
    lines += [*md_table(["sweep", *CLAIM_COLUMNS], claims), ""]
    lines += ["Each claim per task, and each sweep's evaluation protocol: the sweep's own REPORT.md.", ""]
    lines += [f"## Summary ({SUMMARY}: the sweeps' tables stacked)", "", *summaries]
    lines += ["## Figures", "", *figures, "## Commands", "", *commands, ""]
    report = out / "REPORT.md"
    report.write_text("\n".join(lines) + "\n")
    return report
