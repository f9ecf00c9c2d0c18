"""``grainflow bench fluid --quick``: the output JSON and the grid-size independence of the
MG-PCG pressure iteration count."""

import json
import math

from grainflow.cli import main


def _positive_finite(value):
    return isinstance(value, (int, float)) and math.isfinite(value) and value > 0


def test_bench_fluid_quick(tmp_path):
    out = tmp_path / "fluid_bench.json"
    readme = tmp_path / "README.md"
    readme.write_text("# Benchmarks\n\n## Other\n\nkept\n")
    assert main(["bench", "fluid", "--quick", "--in-process", "--steps", "2",
                 "--json", str(out), "--readme", str(readme)]) == 0
    result = json.loads(out.read_text())
    assert result["machine"]["cores"] >= 1
    cases = {r["case"]: r for r in result["cases"]}
    assert set(cases) == {"sediment", "bed", "bed-mgpcg", "bed-2x"}
    for r in cases.values():
        assert r["finite"]
        for key in ("seconds_per_step", "cell_steps_per_second", "peak_rss_mb", "dt",
                    "pressure_iterations_mean"):
            assert _positive_finite(r[key]), (r["case"], key, r[key])
        for key in ("momentum", "les", "pressure"):
            assert _positive_finite(r["split_seconds_per_step"][key]), (r["case"], key)
        assert r["pressure_relative_residual"] <= 1e-6
    assert cases["sediment"]["pressure_method"] == "fft"
    assert cases["bed"]["pressure_method"] == "eigen"
    assert cases["bed-mgpcg"]["pressure_method"] == "mgpcg"
    # MG-PCG iterations independent of the grid size: 2x the cells per axis, at most 2 more
    it = result["pressure_iterations_vs_size"]
    assert len(it) == 2
    small, large = cases["bed-mgpcg"]["pressure_iterations_mean"], \
        cases["bed-2x"]["pressure_iterations_mean"]
    assert abs(small - large) <= 2.0
    text = readme.read_text()
    assert "## Other" in text and "kept" in text and "bench fluid" in text
