"""The write-ups, rebuilt from the finished stages only (never typed by hand).

For each experiment asked for in a folder: `<name>.md` (the paper's layout, each cell our rate with
its 95 % Wilson interval and the paper's number, the significant differences, and how it was
produced: preset, seeds, episodes per cell, corpus sizes, wall time per stage, machine), `<name>.csv`
and `<name>.json` with the same numbers, and the figures as PNG. Cells whose evaluations are not done
yet read "-", so a partial run has a partial write-up.

This module writes the files (`write_table`, `write_reports`); its parts, one job each, are
re-exported from here: results_reading (the finished stages' outcomes), table_statistics (rates,
intervals, tests), tables_markdown (the text) and provenance (how the numbers were produced).
"""

from __future__ import annotations

import csv
import math
from pathlib import Path

from assets.files import write_json_atomic
from experiments import paper
from experiments import plan as P
from experiments.folder import folder_state, folder_versions, requested
from experiments.provenance import provenance, provenance_markdown
# The write-up's parts, by job; re-exported here, where callers and tests import them from.
from experiments.results_reading import fit_rows, success_test, table_data, table_success_test
from experiments.stages import StageStore, episode_records
from experiments.table_statistics import (ALPHA, MIN_BOOTSTRAP_EPISODES, N_BOOT, alignment_drops, comparisons,
                                          force_rows, progress_rows, table_numbers)
from experiments.tables_markdown import (comparison_markdown, drops_markdown, failures_markdown, fit_markdown,
                                         force_markdown, progress_markdown, success_test_markdown, table_markdown)
from tacsim.plain import to_plain

__all__ = ["ALPHA", "MIN_BOOTSTRAP_EPISODES", "N_BOOT", "alignment_drops", "comparison_markdown", "comparisons",
           "drops_markdown", "episode_records", "failures_markdown", "fit_markdown", "fit_rows", "force_markdown",
           "force_rows", "progress_markdown", "progress_rows", "success_test", "success_test_markdown", "table_data",
           "table_markdown", "table_numbers", "table_success_test", "write_reports", "write_table"]


def write_table(root: Path, store: StageStore, marker: dict, planner: P.Planner, name: str, seeds: int) -> list[str]:
    table = paper.TABLES[name]
    data = table_data(store, planner, table, seeds)
    nums = table_numbers(table, data)
    stages = P.plan(name, planner.cfg, seeds, planner.versions)
    prov = provenance(store, marker, stages, planner, seeds)
    md = [f"# {table.title}", "",
          "Each cell: our success rate in sim (%), its 95 % Wilson interval over the pooled evaluation episodes of "
          "all seeds, and the paper's number in parentheses. \"-\": not run yet (or no paper value). The average's "
          f"interval is a bootstrap over seeds, then episodes (given from {MIN_BOOTSTRAP_EPISODES} episodes a cell). "
          f"The last row, in italics, is the task's {paper.REFERENCE_LABEL} on the same draws: what the draws "
          "allow, not a method, in no comparison.", ""]
    first = next(iter(data.values()), {})
    md += success_test_markdown(first.get("success_test"), sum(d["other_test_episodes"] for d in data.values()))
    nums["success_test"] = first.get("success_test")
    md += table_markdown(table, nums)
    md += ["", table.note, "", "## Which differences are significant", ""] + comparison_markdown(nums)
    drops = alignment_drops(table, data)
    nums["alignment_drops"] = drops
    md += ([""] + drops_markdown(drops) if drops else [])
    nums["failures"] = {m: data[m]["failures"] for m in table.methods}
    md += [""] + failures_markdown(nums["failures"], {m for m in table.methods if data[m]["reached"]})
    nums["progress"] = progress_rows(table, data)
    md += [""] + progress_markdown(nums["progress"])
    nums["force"] = force_rows(table, data)
    md += [""] + force_markdown(nums["force"])
    nums["fit"] = fit_rows(store, table, data)
    md += [""] + fit_markdown(nums["fit"])
    md += [""] + provenance_markdown(prov)
    (root / f"{name}.md").write_text("\n".join(md) + "\n")
    with open(root / f"{name}.csv", "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["table", "method", "column", "k", "n", "seeds", "rate", "lo", "hi", "paper"])
        rows = dict(nums["rows"], **({paper.REFERENCE: nums["reference"]} if nums["reference"] else {}))
        for m, row in rows.items():
            for col in table.columns:
                c = row[col]
                w.writerow([name, m, col, c["k"], c["n"], c.get("seeds", ""), _num(c["rate"]), _num(c["lo"]),
                            _num(c["hi"]), "" if c["paper"] is None else c["paper"]])
    write_json_atomic(root / f"{name}.json", to_plain({"table": name, "columns": list(table.columns),
                                                 "methods": list(table.methods),
                                                 "reference_method": paper.REFERENCE, **nums, "provenance": prov}))
    return [f"{name}.md", f"{name}.csv", f"{name}.json"]


def _num(x):
    return "" if x is None or (isinstance(x, float) and math.isnan(x)) else f"{x:.4f}"


def write_reports(root: str | Path) -> list[str]:
    """Every write-up of the folder's experiments, from what is done."""
    from experiments import figures

    root, marker, cfg = folder_state(root)
    store = StageStore(root)
    planner = P.Planner(cfg, folder_versions(marker))
    written = []
    req = requested(marker)
    for name, seeds in req.items():
        if name in paper.TABLES:
            written += write_table(root, store, marker, planner, name, seeds)
        elif name == "fig-primitives":
            written += figures.write_primitives(root, store, marker, planner, seeds)
        elif name == "fig-gate":
            written += figures.write_gate(root, store, marker, planner, seeds)
    if "all" in marker["experiments"]:
        lines = ["# All experiments", "", f"Preset `{marker['preset']}`. Rebuilt by `tacsim experiment report` "
                 "from the stored stages.", ""]
        lines += [f"- [{n}]({n}.md)" for n in P.EXPERIMENTS if n in req]
        from experiments.findings import write_findings

        written += write_findings(root)
        lines += ["- [findings](findings.md): the paper's claims, point by point"]
        (root / "all.md").write_text("\n".join(lines) + "\n")
        written.append("all.md")
    return written
