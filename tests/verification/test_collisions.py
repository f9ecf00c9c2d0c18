"""Binary and wall collisions: restitution, contact time, conservation laws."""

import math

import numpy as np
import pytest

from conftest import TANGENTIAL_MODELS, make_model
from grainflow.dem.interactions import PairParameters, pair_table, Material
from grainflow.dem.model import minimum_collision_time
from grainflow.dem.particles import Particles
from grainflow.dem.walls import PlaneWall
from grainflow.physics.contact.parameters import damping_factor_from_restitution, linear_collision_time

R = 1e-3


def _collide(model, index=0, max_steps=100000):
    touching = 0
    for _ in range(max_steps):
        model.step()
        if model.max_overlap[index] > 0:
            touching += 1
        elif touching:
            return touching * model.dt
    raise AssertionError("contact did not end")


@pytest.mark.parametrize("e", [0.1, 0.3, 0.5, 0.7, 0.9, 0.99])
def test_particle_particle_restitution_and_contact_time(e):
    # dt = t_c/1000: the recovered e converges at first order in dt (the step in which the
    # contact ends carries an O(omega dt) error: 4% at t_c/50, 1.3% at t_c/500 for e = 0.1)
    m = make_model([[0, 0, 0], [2 * R + 1e-7, 0, 0]], R, velocity=[[0.5, 0, 0], [-0.5, 0, 0]],
                   restitution=e, dt_fraction=1000)
    contact_time = _collide(m)
    v = m.particles.velocity
    assert (v[1, 0] - v[0, 0]) / 1.0 == pytest.approx(e, rel=0.01)
    mass = m.particles.mass[0]
    t_c = linear_collision_time(1e4, mass / 2, damping_factor_from_restitution(e))
    assert contact_time == pytest.approx(t_c, rel=0.01)


@pytest.mark.parametrize("e", [0.1, 0.5, 0.9, 0.99])
def test_particle_wall_restitution_and_contact_time(e):
    m = make_model([[0, R + 1e-7, 0]], R, velocity=[[0, -0.3, 0]], restitution=e,
                   walls=[PlaneWall((0, 0, 0), (0, 1, 0))], dt_fraction=500)
    contact_time = _collide(m)
    assert m.particles.velocity[0, 1] / 0.3 == pytest.approx(e, rel=0.01)
    t_c = linear_collision_time(1e4, m.particles.mass[0], damping_factor_from_restitution(e))
    # measured 1.5e-4 off at every e (NUMBA_NUM_THREADS=1 and 2); asserted 1e-3, 6.6 x
    assert contact_time == pytest.approx(t_c, rel=1e-3)


def test_hertz_contact_time_matches_theory():
    # elastic Hertz: t_c = 2.87 (m*^2 / (R* E*^2 v))^(1/5)
    mats = [Material("m", 2500.0, 70e9, 0.25)]
    m = make_model([[0, R + 1e-9, 0]], R, velocity=[[0, -1.0, 0]], restitution=1.0,
                   normal="hertz", walls=[PlaneWall((0, 0, 0), (0, 1, 0))], dt=2e-9,
                   materials=mats)
    contact_time = _collide(m)
    e_star = 1.0 / (2 * (1 - 0.25**2) / 70e9)
    mass = m.particles.mass[0]
    t_c = 2.87 * (mass**2 / (R * e_star**2 * 1.0)) ** 0.2  # wall: m* = m, R* = R
    # measured 5.2e-4 off (NUMBA_NUM_THREADS=1 and 2), about the rounding of the constant
    # 2.87 (2.868); asserted 3e-3, 5.8 x
    assert contact_time == pytest.approx(t_c, rel=3e-3)
    assert m.particles.velocity[0, 1] == pytest.approx(1.0, rel=1e-3)


def _random_box(tangential, restitution=0.7, friction=0.5, n_side=5, seed=3):
    rng = np.random.default_rng(seed)
    spacing = 2.3 * R
    grid = np.stack(np.meshgrid(*[np.arange(n_side)] * 3, indexing="ij"), -1).reshape(-1, 3)
    pos = (grid - (n_side - 1) / 2) * spacing + rng.uniform(-0.1, 0.1, grid.shape) * R
    vel = -pos * 200.0 + rng.normal(0, 0.1, pos.shape)  # converge: many collisions
    omg = rng.normal(0, 50.0, pos.shape)
    return make_model(pos, R * rng.uniform(0.9, 1.1, len(pos)), velocity=vel,
                      angular_velocity=omg, restitution=restitution, friction=friction,
                      tangential=tangential, lower=(-0.05,) * 3, upper=(0.05,) * 3)


def _momenta(m):
    p = m.particles
    linear = (p.mass[:, None] * p.velocity).sum(0)
    angular = (np.cross(p.position, p.mass[:, None] * p.velocity)
               + p.inertia[:, None] * p.angular_velocity).sum(0)
    return linear, angular


@pytest.mark.parametrize("tangential", TANGENTIAL_MODELS)
def test_newton_third_law_and_momentum_conservation(tangential):
    m = _random_box(tangential)
    lin0, ang0 = _momenta(m)
    scale_lin = float((m.particles.mass * np.linalg.norm(m.particles.velocity, axis=1)).sum())
    scale_ang = scale_lin * 0.01
    saw_contacts = 0
    for _ in range(1000):
        m.step()
        saw_contacts = max(saw_contacts, int(m.contact_count.sum()))
        # the pair forces sum to zero to round-off (Newton's third law)
        assert np.abs(m.force.sum(0)).max() <= 1e-12 * np.abs(m.force).sum()
    lin, ang = _momenta(m)
    assert saw_contacts > 20
    assert np.abs(lin - lin0).max() <= 1e-12 * scale_lin
    assert np.abs(ang - ang0).max() <= 1e-12 * scale_ang


def test_energy_conserved_for_elastic_frictionless_collisions():
    m = _random_box("A", restitution=1.0, friction=0.0)
    m.dt = m.dt / 2
    p = m.particles

    def energy():
        t, r = p.kinetic_energy()
        elastic = 0.0  # spring energy 1/2 k delta^2 per pair (half lists: each pair once)
        for i in range(p.count):
            for k in range(m.neighbor_count[i]):
                j = m.neighbors[i, k]
                overlap = p.radius[i] + p.radius[j] - np.linalg.norm(p.position[j] - p.position[i])
                if overlap > 0:
                    elastic += 0.5 * 1e4 * overlap**2
        return t + r + elastic

    e0 = energy()
    contacts = 0
    for _ in range(1500):
        m.step()
        contacts += int(m.contact_count.sum())
    assert contacts > 1000
    # velocity Verlet: bounded energy error, stated drift <= 0.1 % over many collisions
    assert energy() == pytest.approx(e0, rel=1e-3)
