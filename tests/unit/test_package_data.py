"""The reference data shipped inside the package (``grainflow.data``): every table and digitised
experiment is there with its provenance header, and the readers take the packaged files."""

import pytest

from grainflow.data import KINDS, reference_names, reference_path, reference_text
from grainflow.validation import experiment_file, read_reference_csv, table_file


def test_every_packaged_file_has_a_provenance_header_and_rows():
    for kind in KINDS:
        names = reference_names(kind)
        assert names
        for name in names:
            text = reference_text(kind, name)
            assert text.startswith("#"), f"{kind}/{name}: no provenance header"
            header, rows = read_reference_csv(reference_path(kind, name))
            assert header and rows, f"{kind}/{name}"


def test_the_files_the_code_reads_are_packaged():
    tables = {"bouncing_spheres.csv", "oscillating_sphere.csv", "sediment_cases.csv",
              "sediment_quadrant.csv", "settling_spheres.csv", "sscp1_bed.csv",
              "sediment_sensitivity_base.csv"}
    experiments = {"mfix_DEM04_sliding_sphere_slip_to_roll.csv",
                   "mfix_DEM05_kharaz2001_oblique.csv", "mkm1999_channel_re180.csv"}
    experiments |= {f"tencate2002_E{i}_{q}_vs_time.csv" for i in range(1, 5)
                    for q in ("velocity", "gap")}
    assert tables <= set(reference_names("tables"))
    assert experiments <= set(reference_names("experiments"))
    assert table_file("sscp1_bed.csv").read_text() == reference_text("tables", "sscp1_bed.csv")
    _, rows = read_reference_csv(experiment_file("mkm1999_channel_re180.csv"))
    assert rows[0]["y_plus"] == 0.0 and rows[-1]["y_over_h"] == pytest.approx(1.0)


def test_unknown_files_and_kinds_raise():
    with pytest.raises(FileNotFoundError):
        reference_path("tables", "no_such_table.csv")
    with pytest.raises(ValueError):
        reference_path("figures", "sscp1_bed.csv")
