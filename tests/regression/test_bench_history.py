"""``grainflow bench history --repeat N``: at each n the models alternate over N rounds;
rows carry the median cost per particle-step with its min and max; ``--repeat 1`` keeps
the rows."""

import json

from grainflow.bench.history import run_history_bench
from grainflow.cli import main


def test_repeat_two_rounds_give_median_min_max(tmp_path, capsys):
    out = tmp_path / "history.json"
    assert main(["bench", "history", "--particles", "50", "--elapsed", "10,100",
                 "--repeat", "2", "--json", str(out)]) == 0
    rows = json.loads(out.read_text())
    assert [(r["model"], r["steps"]) for r in rows] == [
        (m, n) for m in ("basset", "window", "reduced") for n in (10, 100)]
    for r in rows:
        assert r["skipped"] is None and r["rounds"] == 2
        cost = r["round_ns_per_particle_step"]
        assert len(cost) == 2 and r["ns_per_particle_step_min"] == min(cost) > 0.0
        assert r["ns_per_particle_step_max"] == max(cost)
        assert r["ns_per_particle_step"] == r["ns_per_particle_step_median"]
        assert abs(r["particle_steps_per_second_max"] * min(cost) - 1e9) <= 1e-3
    # the full Basset state holds n plus every timed step (3 per round)
    assert rows[1]["capacity"] == 100 + 2 * 3
    assert "median of 2 alternating rounds" in capsys.readouterr().out


def test_repeat_one_keeps_the_rows():
    rows = run_history_bench(particles=20, steps_list=(10,), models=("basset", "reduced"))
    assert [r["capacity"] for r in rows] == [13, None]
    assert all("rounds" not in r and r["ns_per_particle_step"] > 0.0 for r in rows)
