"""``grainflow bench dem --repeat N``: N rounds of the same bed, the median, min and max of
particle-steps/s (and, with ``--model hard_sphere``, hard and soft alternating with the
per-round ratio); ``--repeat 1`` keeps the single-run output."""

import json

from grainflow.bench.dem import format_rounds, run_dem_bench, summarize_rounds
from grainflow.cli import main


def test_repeat_two_rounds_give_median_min_max(tmp_path, capsys):
    out = tmp_path / "dem.json"
    assert main(["bench", "dem", "--size", "10k", "--steps", "2", "--warmup", "1",
                 "--repeat", "2", "--json", str(out)]) == 0
    (r,) = json.loads(out.read_text())
    assert r["repeat"] == 2 and len(r["rounds"]) == 2
    rates = [x["particle_steps_per_second"] for x in r["rounds"]]
    assert r["particle_steps_per_second_min"] == min(rates) > 0.0
    assert r["particle_steps_per_second_max"] == max(rates)
    assert abs(r["particle_steps_per_second_median"] - 0.5 * sum(rates)) <= 1e-9 * max(rates)
    # the top-level figures are a real round's (the lower middle one for an even N)
    assert r["particle_steps_per_second"] == min(rates)
    text = capsys.readouterr().out
    assert "median of 2" in text and text.count("particle-steps/s") == 3


def test_repeat_one_keeps_the_single_result(tmp_path):
    out = tmp_path / "dem.json"
    assert main(["bench", "dem", "--size", "10k", "--steps", "2", "--warmup", "1",
                 "--json", str(out)]) == 0
    (r,) = json.loads(out.read_text())
    assert "repeat" not in r and "rounds" not in r and r["particle_steps_per_second"] > 0.0


def test_hard_sphere_rounds_alternate_and_pair_the_ratio(tmp_path, capsys):
    out = tmp_path / "hard.json"
    assert main(["bench", "dem", "--size", "10k", "--model", "hard_sphere", "--steps", "1",
                 "--warmup", "1", "--repeat", "2", "--json", str(out)]) == 0
    hard, soft = json.loads(out.read_text())
    assert hard["collision_model"] == "hard_sphere" and soft["collision_model"] == "soft_sphere"
    assert hard["repeat"] == soft["repeat"] == 2
    ratios = [h["simulated_seconds_per_wall_second"] / s["simulated_seconds_per_wall_second"]
              for h, s in zip(hard["rounds"], soft["rounds"])]
    assert abs(hard["hard_over_soft_simulated_min"] - min(ratios)) <= 1e-12 * max(ratios)
    assert abs(hard["hard_over_soft_simulated_max"] - max(ratios)) <= 1e-12 * max(ratios)
    assert "alternating rounds" in capsys.readouterr().out


def test_summary_of_three_rounds_is_the_median_round():
    rounds = [run_dem_bench("10k", steps=2, warmup=1, cells=(2, 3, 2)) for _ in range(3)]
    s = summarize_rounds(rounds)
    rates = sorted(r["particle_steps_per_second"] for r in rounds)
    assert s["particles"] == 48 and s["particle_steps_per_second"] == rates[1]
    assert s["particle_steps_per_second_median"] == rates[1]
    assert (s["particle_steps_per_second_min"], s["particle_steps_per_second_max"]) == \
        (rates[0], rates[2])
    assert "median of 3" in format_rounds(s)
