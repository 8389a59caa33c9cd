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


def test_the_lost_point_of_a_recorded_episode():
    # Observation 0 (the reset's) then one per step: held to step 3, then off the gel.
    g = [1.0] * 4 + [0.0] * 25
    assert run_details.lost_part_step(g, 20) == 23  # touched at step 3; 20 steps off it
    assert run_details.lost_part_step(g[:23], 20) is None
    assert run_details.lost_part_step([1.0] * 4 + [0.0] * 15 + [2.0] + [0.0] * 20, 20) == 39
    assert run_details.lost_part_step([1.0] + [0.0] * 20, 20) == 20  # let go at the first step
    assert run_details.longest_gap_before_last_touch([1.0, 0, 0, 1.0, 0, 1.0, 0, 0, 0]) == 2
    assert run_details.longest_gap_before_last_touch([0.0, 0.0]) == 0


def test_lost_part_savings_read_a_run_folder(tmp_path):
    out = tmp_path / "exp"
    runner.run("table1", "smoke", out, progress=False, functions=fakes.FUNCTIONS, log=lambda *_: None)
    lines = run_details.lost_part_savings(out)
    # The fakes' episodes never leave the gel for long: nothing would have ended early.
    assert lines[0].startswith("seed 0: ") and lines[0].endswith("of them after the lost point (0 %); successes it would cut: 0")
    assert any(line.startswith("tacsim/LightbulbScrewing-v0: lost_part_steps 140;") for line in lines[1:])


def test_compare_runs_pairs_the_same_cells_and_names_those_whose_successes_differ(tmp_path):
    a, b = tmp_path / "a", tmp_path / "b"
    for out in (a, b):
        runner.run("table1", "smoke", out, progress=False, functions=fakes.FUNCTIONS, log=lambda *_: None)
    lines = run_details.compare_runs(a, b, seed=0)
    assert int(lines[0].split()[0]) > 0 and lines[0].endswith("; 0 cells differ")
    # One episode of one cell turned into a failure: that cell is named.
    import json
    path = next((b / "stages" / "eval").glob("vla-s0-PegInHole-v0-nominal-*/eval/episodes.jsonl"))
    recs = [json.loads(x) for x in path.read_text().splitlines()]
    recs[0]["success"] = not recs[0]["success"]
    path.write_text("".join(json.dumps(r) + "\n" for r in recs))
    lines = run_details.compare_runs(a, b, seed=0)
    assert lines[0].endswith("; 1 cells differ") and lines[-1].startswith("- vla-s0-PegInHole-v0-nominal: ")
