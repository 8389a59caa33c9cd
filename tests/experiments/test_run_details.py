"""experiments.run_details: the readings bench/cpu_run_details.py prints, on a folder the fakes ran."""

from experiments import paper, run_details, runner
from tests.experiments import fakes


def test_table1_per_seed_and_stage_times_read_the_finished_stages(tmp_path):
    out = tmp_path / "exp"
    runner.run("table1", "smoke", out, progress=False, functions=fakes.FUNCTIONS, log=lambda *_: None)
    rows = run_details.table1_per_seed(out)
    assert rows[0].startswith("Table I per seed (0)")
    assert rows[1] == "| Method | " + " | ".join(c.name for c in paper.TABLE1.cells) + " | Avg per seed |"
    assert [r.split("`")[1] for r in rows[3:]] == list(paper.TABLE1.methods)
    assert all("-" not in r.split("|")[2] for r in rows[3:])  # every cell done: counts, not dashes
    times = run_details.stage_times(out, seed=0)
    assert times[-2].startswith("all: ") and any(t.startswith("eval: ") for t in times)
    # Every stage recorded the machine's speed as it started (experiments.stages.speed_probe).
    assert times[-1].startswith("speed probe at stage start: median ") and times[-1].endswith(" stages")
    evals = list(run_details.nominal_evaluations(out, ["vla"]))
    assert evals and all(m == "vla" and s == 0 for m, s, _ in evals)


def test_merged_seconds_is_the_union_of_stage_spans():
    # Two stages side by side (0-10 and 5-12), then one alone (20-25), one inside the first (2-3).
    assert run_details.merged_seconds([(0, 10), (5, 12), (20, 25), (2, 3)]) == 17
    assert run_details.merged_seconds([]) == 0
    assert run_details.merged_seconds([(3, 4)]) == 1
