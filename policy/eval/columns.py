"""The paper's main-table columns (Table I): which task and which outcome each one reports.

Their one home: the evaluator's summary (`policy.eval.summary`) and the experiment tables
(`experiments.paper.TABLE1`) both read them from here.
"""

from __future__ import annotations

# (column, task, metric): metric "alignment" = aligned at some step (A), "success" = the task's success (I).
COLUMNS = (("Lightbulb-A", "tacsim/LightbulbScrewing-v0", "alignment"),
           ("Lightbulb-I", "tacsim/LightbulbScrewing-v0", "success"),
           ("Plug-A", "tacsim/PlugInsertion-v0", "alignment"), ("Plug-I", "tacsim/PlugInsertion-v0", "success"),
           ("Peg-A", "tacsim/PegInHole-v0", "alignment"), ("Peg-I", "tacsim/PegInHole-v0", "success"),
           ("Transfer", "tacsim/PegTransfer-v0", "success"), ("Wiping", "tacsim/PlateWiping-v0", "success"))
