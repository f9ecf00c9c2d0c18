"""Case files: loading, overrides, and the error messages for bad input."""

import tomllib

import pytest

from grainflow.cases import CASES, case_data, load_case
from grainflow.cases.builder import build_model
from grainflow.config import CaseConfig, ConfigError, from_dict, to_toml
from grainflow.cases import load_config


def test_every_registered_case_round_trips_through_toml():
    for name in CASES.names():
        config = load_case(name)
        again = load_config(tomllib.loads(to_toml(config)))
        assert again == config


def test_override_sets_nested_values():
    config = load_case("settle-box", ["time.end_time=0.1", "contact.tangential_model=\"C\"",
                                      "materials.0.density=2600", "contact.tangential_model=D"])
    assert config.time.end_time == 0.1
    assert config.materials[0].density == 2600.0
    assert config.contact.tangential_model == "D"


@pytest.mark.parametrize("override, words", [
    ("contact.restitution_coeficient=0.5", ["contact.restitution_coeficient", "did you mean",
                                            "restitution_coefficient"]),
    ("materials.0.density=-5", ["materials[0].density", "-5", "kg/m^3", "> 0.0"]),
    ("contact.restitution_coefficient=1.2", ["contact.restitution_coefficient", "1.2", "<= 1.0"]),
    ("contact.friction_coefficient=-0.1", ["contact.friction_coefficient", "-0.1", ">= 0.0"]),
    ("contact.tangential_model=E", ["contact.tangential_model", "'E'", "A-limited"]),
    ("time.integrator=rk4", ["time.integrator", "rk4", "velocity_verlet"]),
    ("time.end_time=\"long\"", ["time.end_time", "expected a number"]),
])
def test_bad_values_name_key_value_unit_and_range(override, words):
    with pytest.raises(ConfigError) as err:
        load_case("settle-box", [override])
    for word in words:
        assert word in str(err.value)


def test_time_step_beyond_tenth_of_collision_time_is_rejected():
    config = load_case("settle-box", ["time.dt=5e-5"])
    with pytest.raises(ConfigError) as err:
        build_model(config)
    assert "time.dt = 5e-05 s" in str(err.value) and "t_c/10" in str(err.value)


def test_particles_outside_domain_are_rejected():
    config = load_case("settle-box", ["particles.insert.0.region_upper=[0.05, 0.2, 0.05]"])
    with pytest.raises(ConfigError) as err:
        build_model(config)
    assert "outside the domain" in str(err.value)


def test_initial_overlap_beyond_bound_is_rejected():
    config = load_case("fcc-bed", ["particles.initial_overlap_limit=0.005"])
    with pytest.raises(ConfigError) as err:
        build_model(config)
    assert "overlaps by 0.01" in str(err.value) and "initial_overlap_limit" in str(err.value)


def test_too_many_particles_for_region():
    config = load_case("settle-box", ["particles.insert.0.count=200000"])
    with pytest.raises(ConfigError) as err:
        build_model(config)
    assert "particles.insert[0].count = 200000" in str(err.value)


def test_saturated_region_reports_how_many_fit():
    config = load_case("settle-box", ["particles.insert.0.count=900",
                                      "particles.insert.0.region_upper=[0.05, 0.04, 0.05]"])
    with pytest.raises(ConfigError) as err:
        build_model(config)
    assert "only" in str(err.value) and "fit without overlap" in str(err.value)


def test_elastic_models_require_moduli():
    with pytest.raises(ConfigError) as err:
        load_case("settle-box", ["contact.normal_model=hertz"])
    assert "youngs_modulus" in str(err.value)


def test_unknown_top_level_table():
    with pytest.raises(ConfigError) as err:
        from_dict(CaseConfig, {"tme": {}})
    assert "did you mean 'time'" in str(err.value)


def test_fcc_bed_is_the_benchmark_lattice():
    model, info = build_model(load_case("fcc-bed"))
    # 8 x 10 x 8 FCC cells, nearest-neighbour distance 0.99 d: 12 contacts in the bulk
    assert info["particles"] == 8 * 10 * 8 * 4
    assert model.contact_count.max() == 12
