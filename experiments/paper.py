"""The paper's tables as data: row and column layout, which episodes each cell counts, and its numbers.

Source: ResTacVLA ("Feeling the Unexpected", IROS 2026), Tables I-III (see ../shared/design/REFERENCE.md).
Every cell of a table is a success rate over evaluation episodes; `Cell` says which task, which suite
and which episode outcome (`aligned` for the A columns, `success` otherwise) it counts.
"""

from __future__ import annotations

from dataclasses import dataclass

from policy.eval.columns import COLUMNS

LIGHTBULB = "tacsim/LightbulbScrewing-v0"
PLUG = "tacsim/PlugInsertion-v0"
PEG = "tacsim/PegInHole-v0"
TRANSFER = "tacsim/PegTransfer-v0"
WIPING = "tacsim/PlateWiping-v0"
TASKS = (LIGHTBULB, PLUG, PEG, TRANSFER, WIPING)

# Method names as the paper prints them.
METHOD_LABELS = {
    "vla": "pi0.5 (vision only)",
    "dp": "DP w/o T",
    "vla-tresnet": "pi0.5 w/ T-ResNet",
    "vla-tunit": "pi0.5 w/ T-UniT",
    "dp-restac": "DP w/ T-ResTac",
    "restacvla": "ResTacVLA",
    "restacvla-novq": "w/o VQ (continuous)",
    "restacvla-nogate": "w/o gating (g = 1)",
}

# Every table's reference row: the task's scripted expert on the same draws (privileged state, no cameras, no
# touch). Not a method and never compared: it says what each cell's draws allow (a cell the expert cannot do
# bounds every method) and what force the task needs (each table's "How hard the policies press").
REFERENCE = "expert"
REFERENCE_LABEL = "scripted expert (privileged state; the ceiling)"


@dataclass(frozen=True)
class Cell:
    """One column of a table: the episodes of `task` under `suite`, counting `outcome` (aligned|success)."""

    name: str
    task: str
    suite: str = "nominal"
    outcome: str = "success"


@dataclass(frozen=True)
class Table:
    """A table: methods (rows) x cells (columns), an average column over `average_of`, the paper's numbers.

    paper: {method: {column name: percent}}; the average column is named `average`.
    """

    name: str
    title: str
    methods: tuple[str, ...]
    cells: tuple[Cell, ...]
    average: str | None
    average_of: tuple[str, ...]
    paper: dict
    note: str = ""

    @property
    def columns(self) -> tuple[str, ...]:
        return tuple(c.name for c in self.cells) + ((self.average,) if self.average else ())


# Table I's columns are the evaluator's (policy.eval.columns): an A column counts aligned episodes.
_T1_CELLS = tuple(Cell(name, task, outcome="aligned" if metric == "alignment" else "success")
                  for name, task, metric in COLUMNS)
_T1_COLS = tuple(c.name for c in _T1_CELLS)


def _row(*v):
    return dict(zip(_T1_COLS + ("Avg",), v))


TABLE1 = Table(
    name="table1", title="Table I: success rates (%) on the five contact-rich tasks (A = alignment, I = interaction)",
    methods=("vla", "dp", "vla-tresnet", "vla-tunit", "dp-restac", "restacvla"),
    cells=_T1_CELLS, average="Avg", average_of=_T1_COLS,
    paper={
        "vla": _row(28.0, 8.0, 36.0, 20.0, 46.7, 40.0, 26.7, 20.0, 28.2),
        "dp": _row(20.0, 0.0, 28.0, 16.0, 40.0, 26.7, 13.3, 6.7, 18.8),
        "vla-tresnet": _row(16.0, 0.0, 32.0, 24.0, 40.0, 40.0, 20.0, 13.3, 23.2),
        "vla-tunit": _row(28.0, 12.0, 40.0, 32.0, 73.3, 53.3, 66.7, 33.3, 42.3),
        "dp-restac": _row(32.0, 12.0, 32.0, 28.0, 66.7, 60.0, 40.0, 33.3, 38.0),
        "restacvla": _row(56.0, 32.0, 68.0, 60.0, 86.7, 80.0, 60.0, 60.0, 62.8),
    },
    note="Avg is the mean of the eight columns, as the paper's.")

# The paper prints only the average over plug insertion (success) and plate wiping per configuration.
TABLE2 = Table(
    name="table2", title="Table II: ablation, success rate (%) averaged over plug insertion and plate wiping",
    methods=("restacvla", "restacvla-novq", "restacvla-nogate", "vla"),
    cells=(Cell("Plug-I", PLUG), Cell("Wiping", WIPING)), average="Avg", average_of=("Plug-I", "Wiping"),
    paper={"restacvla": {"Avg": 60.0}, "restacvla-novq": {"Avg": 33.3}, "restacvla-nogate": {"Avg": 46.7},
           "vla": {"Avg": 20.0}},
    note="The paper gives only the average (and its difference to the full model); per-task cells have no paper value.")

# Column order as the paper's Table III.
TABLE3 = Table(
    name="table3", title="Table III: robustness, success rate (%) under perturbations",
    methods=("vla", "vla-tunit", "restacvla"),
    cells=(Cell("Dynamic", PEG, "target"), Cell("Height (+)", WIPING, "height+"),
           Cell("Height (-)", WIPING, "height-"), Cell("Grasp", PLUG, "grasp")),
    average=None, average_of=(),
    paper={"vla": {"Dynamic": 26.7, "Height (+)": 33.3, "Height (-)": 0.0, "Grasp": 8.0},
           "vla-tunit": {"Dynamic": 40.0, "Height (+)": 46.7, "Height (-)": 13.3, "Grasp": 20.0},
           "restacvla": {"Dynamic": 66.7, "Height (+)": 53.3, "Height (-)": 40.0, "Grasp": 52.0}},
    note="Dynamic: the peg-in-hole target jumps 3-5 cm during execution; Height: the wiping plate 2 cm higher / "
         "lower; Grasp: plug insertion with the plug +-5 mm / +-10 deg off in the hand.")

TABLES = {t.name: t for t in (TABLE1, TABLE2, TABLE3)}

# The method the t-SNE and gate figures show, and the task of the gate figure (Fig. "gate" of the paper).
FIGURE_METHOD = "restacvla"
GATE_TASK = LIGHTBULB
# The paper's five phases of the gate figure (tasks.base.PHASES; "interaction" is screwing for the bulb).
GATE_PHASE_LABELS = {"approach": "approach", "pre-contact": "pre-contact", "alignment": "alignment",
                     "interaction": "screwing", "success": "success"}
# The phases the gate claim calls free space and contact (the figure's ratio and the findings' verdict).
GATE_FREE_PHASES, GATE_CONTACT_PHASES = ("approach", "pre-contact"), ("alignment", "interaction")
