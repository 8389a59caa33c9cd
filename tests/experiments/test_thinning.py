"""experiments.thinning (issue 31, requirement 5): exported evaluation records keep what the write-ups read and drop
the rest, so the write-ups and RESULTS.md's run details read the same from a thinned folder as from the full one."""

import json
import shutil

from experiments import runner
from experiments import thinning as T
from experiments.report import write_reports
from experiments.run_details import episode_endings
from tests.experiments import fakes


def _outputs(root):
    """Every write-up's text, less its 'generated' time stamp."""
    out = {}
    for p in sorted(root.glob("*.md")) + sorted(root.glob("*.json")) + sorted(root.glob("*.csv")):
        if p.name == "experiment.json":
            continue
        lines = [x for x in p.read_text().splitlines() if "generated" not in x]
        out[p.name] = "\n".join(lines)
    return out


def test_a_thinned_folder_reports_exactly_what_the_full_one_does(tmp_path):
    full = tmp_path / "full"
    runner.run("all", "smoke", full, progress=False, functions=fakes.FUNCTIONS, log=lambda *_: None)
    thin = tmp_path / "thin"
    shutil.copytree(full, thin)
    got = T.thin_folder(thin)
    assert got["files"] > 10 and got["bytes_after"] < got["bytes_before"]  # results/cpu: 17.0 MB -> 3.1 MB
    write_reports(full)
    write_reports(thin)
    a, b = _outputs(full), _outputs(thin)
    assert a == b and "table1.md" in a
    assert episode_endings(full) == episode_endings(thin)
    assert T.thin_folder(thin)["bytes_after"] == got["bytes_after"], "thinning twice changes nothing"


def test_thin_record_keeps_phases_exactly_and_summarises_the_series():
    rec = {"phase_per_step": ["approach"] * 3 + ["alignment"] * 2 + ["approach"], "steps": 5,
           "lateral_error_mm_per_step": [5.0, 2.0, 0.4, 0.9, 1.0, 3.0],
           "gel_force_per_step": [0.0, 0.0, 2.0, 4.0, 6.0, 0.0], "ft_force_per_step": [0.0, 0.01, 1.0, 3.0, 5.0, 7.0],
           "chunks": [{"step": 0, "gate": 0.123456789, "code": 3}], "success": True}
    t = T.thin_record(rec)
    assert "phase_per_step" not in t and T.phases(t) == rec["phase_per_step"] == T.phases(rec)
    assert T.closest_lateral_mm(t) == T.closest_lateral_mm(rec) == 0.4 and t["lateral_error_mm_final"] == 3.0
    assert t["ft_force_contact"] == {"steps": 4, "median_n": 4.0, "p90_n": 6.4, "max_n": 7.0}  # 0.01 N is not contact
    assert t["gel_force_contact"]["median_n"] == 4.0
    assert T.force_facts(t) == T.force_facts(rec) == {"gel_final_n": 0.0, "gel_steps": 3, "gel_first_zero": 0,
                                                      "ft_last50_median_n": 2.0}
    assert "chunks" not in t and t["chunk_columns"] == {"step_first": 0, "step_gaps": [], "code": [3], "gate": [0.1235]}
    assert T.chunks(t) == [{"step": 0, "gate": 0.1235, "code": 3}] and t["thinned"] == T.THIN_FORMAT
    assert T.thin_record(t) == t
    json.dumps(t)


def test_chunk_columns_give_back_every_query_and_upgrade_a_format_1_record():
    queries = [{"step": 0}, {"step": 2, "gate": 0.5, "sigma": 0.25}, {"step": 3, "gate": float("nan")}]
    t = T.thin_record({"chunks": queries, "success": False})
    assert t["chunk_columns"] == {"step_first": 0, "step_gaps": [[2, 1], [1, 1]],
                                  "gate": [None, 0.5, t["chunk_columns"]["gate"][2]], "sigma": [None, 0.25, None]}
    back = T.chunks(t)
    assert [c["step"] for c in back] == [0, 2, 3] and back[1] == {"step": 2, "gate": 0.5, "sigma": 0.25}
    # Steps every 2, then re-planned every step in contact, then every 2 again: four runs of gaps give them back.
    steps = [0, 2, 4, 6, 7, 8, 9, 11, 13, 20]
    cols = T.thin_record({"chunks": [{"step": t} for t in steps]})["chunk_columns"]
    assert cols["step_gaps"] == [[2, 3], [1, 3], [2, 2], [7, 1]]
    assert [c["step"] for c in T.chunks({"chunk_columns": cols})] == steps
    assert T.chunks(T.thin_record({"chunks": []})) == []
    assert "gate" not in back[0] and back[2]["gate"] != back[2]["gate"]  # a NaN gate stays NaN (the figure drops it)
    old = {"chunks": [{"step": 0, "gate": 0.1235}], "phase_runs": [["approach", 1]], "thinned": 1}
    up = T.thin_record(old)  # results folders thinned before columns: brought to format 2, the phases kept
    assert up["thinned"] == T.THIN_FORMAT and T.chunks(up) == old["chunks"] and up["phase_runs"] == old["phase_runs"]


def test_export_writes_thinned_records(tmp_path):
    run, res = tmp_path / "run", tmp_path / "res"
    runner.run("fig-gate", "smoke", run, progress=False, functions=fakes.FUNCTIONS, log=lambda *_: None)
    runner.export(run, res)
    recs = [json.loads(x) for p in res.glob("stages/eval/*/eval/episodes.jsonl") for x in p.read_text().splitlines()]
    assert recs and all(r["thinned"] == T.THIN_FORMAT and "phase_runs" in r for r in recs)
