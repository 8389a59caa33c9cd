"""A table's numbers as markdown: the cells (rate, interval, the paper's number) with the scripted expert's
reference row, the significant differences, the alignment drops, the failures, the phases reached, the force
in contact against the expert's, the policies' fit and a note when an older success test made them."""

from __future__ import annotations

import math

from experiments import paper
from experiments.table_statistics import ALPHA, N_BOOT


def success_test_markdown(test: int | None, other: int) -> list[str]:
    """What the reader must know about the success test behind a table (empty when it is today's)."""
    from tasks.outcome import SUCCESS_TEST_VERSION
    lines = []
    if test is not None and test != SUCCESS_TEST_VERSION:
        lines += [f"**Made under an older success test** (test {test}; today's is {SUCCESS_TEST_VERSION}, "
                  "tasks/outcome.py): a part let go that fell into place counted as a success, PegTransfer's "
                  "target post could not be seen, and a dropped ring read as released. These numbers are not "
                  "comparable with tables made since; re-run into a new --out.", ""]
    if other:
        lines += [f"{other} stored evaluation episodes were judged by another success test and are left out "
                  "(not pooled with these).", ""]
    return lines


def drops_markdown(drops: list[dict]) -> list[str]:
    if not drops:
        return []
    lines = ["## From alignment (A) to interaction (I)", "",
             "The same episodes scored twice; p: exact McNemar test on the episodes aligned but not completed "
             "against completed but not aligned, Holm-corrected over the table.", "",
             "| Method | task | A | I | A - I | episodes | p | significant |", "|---|---|---|---|---|---|---|---|"]
    for d in drops:
        lines.append(f"| `{d['method']}` | {d['task'].split('/')[-1]} | {_pct(d['A'])} | {_pct(d['I'])} | "
                     f"{100 * (d['A'] - d['I']):+.1f} | {d['n']} | {d['p']:.3g} | {'yes' if d['significant'] else 'no'} |")
    return lines


def progress_markdown(rows: list[dict]) -> list[str]:
    if not rows:
        return []
    from tasks.base import PHASES

    shown = PHASES[1:]
    lines = ["## How far the episodes got", "",
             "Share of episodes (%) that reached each phase at least once (tasks.base phases; seeds pooled), from "
             "episodes.jsonl `phases_reached`. Closest: the median over episodes of the held part's smallest "
             "distance from the target's axis (mm, `lateral_error_mm_per_step`; - where the task has none).", "",
             "| Method | task | suite | episodes | " + " | ".join(shown) + " | closest (mm) |",
             "|---|---|---|---|" + "---|" * len(shown) + "---|"]
    for r in rows:
        near = r.get("closest_mm")
        lines.append(f"| {_who(r['method'])} | {r['task'].split('/')[-1]} | {r['suite']} | {r['episodes']} | "
                     + " | ".join(_pct(r["reached"][p]) for p in shown) + f" | {'-' if near is None else f'{near:.1f}'} |")
    return lines


def fit_markdown(rows: list[dict]) -> list[str]:
    if not rows:
        return []
    lines = ["## How well each policy fits held-out demonstrations", "",
             "Action MSE (normalised actions) on the demonstration frames held out of training, against always "
             "predicting the mean action; ratio = policy / mean (1 = learned nothing beyond the average motion).", "",
             "| Method | seed | steps | held-out MSE | mean-action MSE | ratio | frames | training time |",
             "|---|---|---|---|---|---|---|---|"]
    for r in rows:
        ratio = "-" if r["ratio"] is None else f"{r['ratio']:.2f}"
        lines.append(f"| `{r['method']}` | {r['seed']} | {r['steps']} | {_f4(r['val_action_mse'])} | "
                     f"{_f4(r['mean_action_mse'])} | {ratio} | {r['val_frames'] or '-'} | "
                     f"{r['train_seconds'] / 60:.1f} min |")
    return lines


def _who(method: str) -> str:
    """A row's method as the tables print it: code for a method, italics for the expert's reference row."""
    return f"*{method}*" if method == paper.REFERENCE else f"`{method}`"


def _f4(x) -> str:
    return "-" if x is None else f"{x:.4f}"


def failures_markdown(failures: dict, evaluated: set | None = None) -> list[str]:
    """How the failed episodes of each method ended (policy.eval's `failure`: timeout, force_limit, ...)."""
    reasons = sorted({r for f in failures.values() for r in f})
    if not reasons:
        return []
    lines = ["## How the failed episodes ended", "",
             "Counts over this table's evaluations (episodes.jsonl `failure`; an episode is counted once even "
             "where it fills an A and an I column).", "",
             "| Method | " + " | ".join(reasons) + " |", "|---|" + "---|" * len(reasons)]
    for m, f in failures.items():
        if evaluated is not None and m not in evaluated:  # not run yet: no row of zeros that reads as data
            continue
        lines.append(f"| `{m}` | " + " | ".join(str(f.get(r, 0)) for r in reasons) + " |")
    return lines


def _pct(x) -> str:
    return "-" if x is None or (isinstance(x, float) and math.isnan(x)) else f"{100 * x:.1f}"


def _cell_text(c: dict) -> str:
    paper_v = "-" if c["paper"] is None else f"{c['paper']:.1f}"
    if not c["n"] or math.isnan(c["rate"]):
        return f"- ({paper_v})"
    if math.isnan(c["lo"]):
        return f"{_pct(c['rate'])} ({paper_v})"
    return f"{_pct(c['rate'])} [{_pct(c['lo'])}, {_pct(c['hi'])}] ({paper_v})"


def table_markdown(table: paper.Table, nums: dict) -> list[str]:
    cols = table.columns
    lines = ["| Method | " + " | ".join(cols) + " |", "|---|" + "---|" * len(cols)]
    for m in table.methods:
        lines.append(f"| {paper.METHOD_LABELS[m]} (`{m}`) | " + " | ".join(_cell_text(nums["rows"][m][c]) for c in cols) + " |")
    ref = nums.get("reference")
    if ref is not None:
        lines.append(f"| *{paper.REFERENCE_LABEL}* | " + " | ".join(_cell_text(ref[c]) for c in cols) + " |")
    return lines


def force_markdown(rows: list[dict]) -> list[str]:
    """How hard each method pressed the held part on the world, against the scripted expert on the same draws."""
    if not rows:
        return []
    lines = ["## How hard the policies press", "",
             "The held part's force on the world while in contact (above 0.05 N; episodes.jsonl "
             "`ft_force_per_step`): per episode its median, then the median and p90 of those over the episodes "
             "with contact (seeds pooled); x expert: over the scripted expert's median on the same draws.", "",
             "| Method | task | suite | episodes in contact | median (N) | p90 (N) | x expert |",
             "|---|---|---|---|---|---|---|"]
    for r in rows:
        x = "-" if r["x_expert"] is None else f"{r['x_expert']:.2f}"
        lines.append(f"| {_who(r['method'])} | {r['task'].split('/')[-1]} | {r['suite']} | {r['episodes']} | {r['median_n']:.1f} | "
                     f"{r['p90_n']:.1f} | {x} |")
    return lines


def comparison_markdown(nums: dict) -> list[str]:
    comps = nums["comparisons"]
    if not comps:
        return ["No comparison yet (cells missing)."]
    sig = [c for c in comps if c["significant"]]
    head = (f"{len(comps)} comparisons of `{comps[0]['a']}` with the other methods (columns: Fisher's exact test on "
            f"the pooled episodes of all seeds; average: a permutation test, {N_BOOT} shuffles of the method labels "
            f"among each task's pooled episodes), Holm-corrected at a family-wise {ALPHA:.0%}. Intervals of a "
            "difference: 95 %, bootstrap over seeds and episodes.")
    lines = [head, ""]
    if not sig:
        lines.append("**No difference is significant** at this sample size: the table's ordering of methods is "
                     "within noise.")
    else:
        lines.append("Significant differences (points, 95 % bootstrap interval of the difference):")
        lines += [f"- `{c['a']}` - `{c['b']}` on {c['column']}: {100 * c['diff']:+.1f}"
                  + ("" if math.isnan(c["lo"]) else f" [{100 * c['lo']:+.1f}, {100 * c['hi']:+.1f}]")
                  + f", p = {c['p']:.3g} ({c['test']})" for c in sig]
        lines.append(f"\nThe other {len(comps) - len(sig)} differences are not significant.")
    return lines
