"""``grainflow bench poisson --repeat N``: the methods alternate over N rounds; rows carry
the median solve time and the min / max of cell-solves/s; ``--repeat 1`` keeps the rows."""

import json

from grainflow.cli import main


def test_repeat_two_rounds_give_median_min_max(tmp_path, capsys):
    out = tmp_path / "poisson.json"
    assert main(["bench", "poisson", "--shapes", "8x8x8,6x8x4", "--repeat", "2",
                 "--json", str(out)]) == 0
    rows = json.loads(out.read_text())
    assert {r["method"] for r in rows if r["shape"] == [8, 8, 8]} == \
        {"fft", "eigen", "mgpcg", "mgpcg-eps"}
    for r in rows:
        assert r["rounds"] == 2 and len(r["round_seconds"]) == 2
        cells = r["shape"][0] * r["shape"][1] * r["shape"][2]
        rates = [cells / t for t in r["round_seconds"]]
        assert r["cell_solves_per_second_min"] == min(rates) > 0.0
        assert r["cell_solves_per_second_max"] == max(rates)
        assert min(rates) <= r["cell_solves_per_second_median"] <= max(rates)
        assert r["seconds_min"] <= r["seconds"] <= r["seconds_max"]
        assert r["relative_residual"] <= 1e-6
    assert "median of 2 alternating rounds" in capsys.readouterr().out


def test_repeat_one_keeps_the_rows(tmp_path, capsys):
    out = tmp_path / "poisson.json"
    assert main(["bench", "poisson", "--shapes", "8x8x8", "--json", str(out)]) == 0
    rows = json.loads(out.read_text())
    assert set(rows[0]) == {"shape", "method", "iterations", "seconds",
                            "cell_solves_per_second", "relative_residual"}
    assert "min cells/s" not in capsys.readouterr().out


def test_bad_shapes_are_refused(capsys):
    assert main(["bench", "poisson", "--shapes", "8x8"]) != 0
