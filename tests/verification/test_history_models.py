"""History-force models: decay function, reduced vs discrete Basset sum, analytic start-up.

The analytic start-up solution (sphere released from rest in quiescent fluid, Stokes drag,
added mass, Basset force; Clift, Grace & Weber 1978, ch. 11; Michaelides 1992, Phys. Fluids A
4, 1579) follows from the Laplace transform of

    m_e dv/dt = W - k v - K_B int_0^t v'(tau) / sqrt(t - tau) dtau,   v(0) = 0,
    m_e = m_p + m_f/2,  W = (m_p - m_f) g,  k = 3 pi mu d,  K_B = (3/2) d^2 sqrt(pi rho_f mu):

    V(s) = W / (s (m_e s + b sqrt(s) + k)),  b = K_B sqrt(pi)   (L{t^-1/2} = sqrt(pi/s)).

With p = sqrt(s) and the roots p_1,2 = (-b +- sqrt(b^2 - 4 m_e k)) / (2 m_e) (complex for the
case below), partial fractions and L^-1{1/(s (sqrt(s) - a))} = (erfcx(-a sqrt(t)) - 1)/a,
erfcx(z) = exp(z^2) erfc(z), give

    v(t) = W / (m_e (p_1 - p_2)) [f(p_1) - f(p_2)],   f(a) = (erfcx(-a sqrt(t)) - 1) / a,

with v -> W/k (p_1 p_2 = k/m_e) as t -> inf and v ~ W t / m_e as t -> 0.
"""

import math

import numpy as np
import pytest
from scipy.special import erfcx

from grainflow.physics import history
from grainflow.physics.history import (HISTORY_MODELS, basset_constant, decay_function,
                                       decay_function_fit, make_history_model)

D, RHO_F, MU = 5e-5, 1000.0, 1e-3
ALL_OPTIONS = {"none": {}, "basset": {"capacity": 50}, "mei-adrian": {"capacity": 50},
               "window": {"capacity": 50}, "reduced": {}}


# ------------------------------------------------------------------ decay function

def test_decay_function_values():
    assert decay_function(1) == 1.0
    for n, g in ((10, 0.5021), (100, 0.1859), (1000, 0.0618)):
        assert round(decay_function(n), 4) == g


def test_decay_function_asymptotic_matches_exact_sum_to_1e5():
    n = np.arange(1, 100_001)
    exact = np.cumsum(1.0 / np.sqrt(n)) / n
    ours = np.array([decay_function(int(k)) for k in n])
    assert np.max(np.abs(ours / exact - 1.0)) < 1e-12
    # the asymptotic formula itself (used above n = 64), checked down to n = 10
    for k in (10, 65, 1000, 100_000):
        x = float(k)
        asym = (2 * math.sqrt(x) + history.ZETA_HALF + 0.5 / math.sqrt(x)
                - x**-1.5 / 24) / x
        assert asym == pytest.approx(exact[k - 1], rel=1e-6)


def test_decay_function_fit_is_a_few_per_cent():
    for n in (1, 2, 5, 10, 11, 100, 1000, 1999, 5000):
        assert decay_function_fit(n) == pytest.approx(decay_function(n), rel=0.05)
    assert decay_function_fit(10) == pytest.approx(1.04 * 10**-0.305)
    assert decay_function_fit(100) == pytest.approx(1.53 * 100**-0.463)


@pytest.mark.parametrize("fn, args", [
    (history.decay_function, (7,)), (history.decay_function, (12345,)),
    (history.decay_function_fit, (50,)), (history.basset_constant, (D, RHO_F, MU)),
    (history.history_time, (3.0, D, 1e-6, 0.632, 0.087)),
    (history.mei_adrian_kernel, (1e-3, D, 1e-6, 20.0, 2.0, 0.105)),
    (history.mei_adrian_basset_ratio, (1e-3, 2.5e-3, 20.0, 2.0, 0.105)),
])
def test_history_laws_jit_equal_python(fn, args):
    assert fn(*args) == pytest.approx(fn.py_func(*args), rel=1e-14)


def test_history_time_equation():
    nu = MU / RHO_F
    assert history.history_time(2.0, D, nu) == pytest.approx(D * D / nu * (0.316 + 0.087)**2)
    assert history.history_time(0.0, D, nu) == math.inf


# ------------------------------------------------------------------ kernels

def test_mei_adrian_kernel_limits():
    nu, re = MU / RHO_F, 50.0
    tau_d = D * D / nu
    small = [history.mei_adrian_kernel(s * tau_d, D, nu, re) /
             history.basset_kernel(s * tau_d, D, nu) for s in (1e-6, 1e-8, 1e-10)]
    assert abs(small[-1] - 1.0) < 1e-4 and abs(small[0] - 1) > abs(small[-1] - 1)
    # K s^2 -> f_H^3 tau_d^2 / (pi Re^3) at large s
    fh = 0.75 + 0.105 * re
    for s in (1e4, 1e6):
        k2 = history.mei_adrian_kernel(s * tau_d, D, nu, re) * s**2
        assert k2 == pytest.approx(fh**3 / (math.pi * re**3), rel=2e-2 if s == 1e4 else 2e-3)
    # Basset normalisation: 3 pi mu d (4 pi s / tau_d)^-1/2 = K_B / sqrt(s)
    s = 1e-3
    assert 3 * math.pi * MU * D * history.basset_kernel(s, D, nu) == pytest.approx(
        basset_constant(D, RHO_F, MU) / math.sqrt(s))


# ------------------------------------------------------------------ interface

@pytest.mark.parametrize("name", HISTORY_MODELS.names())
def test_interface_shapes_and_reset(name):
    model = make_history_model(name, **ALL_OPTIONS[name])
    n, dt = 4, 1e-4
    state = model.init_state(n, dt)
    rng = np.random.default_rng(1)
    for _ in range(10):
        explicit, implicit = model.split(state, D, RHO_F, MU, dt)
        assert explicit.shape == (n, 3) and implicit.shape == (n,)
        assert np.all(implicit >= 0.0)
        du = rng.normal(size=(n, 3)) * 1e-4
        model.commit(state, du, np.full(n, 1e-3), D, RHO_F, MU, dt)
    mask = np.array([True, False, True, False])
    model.reset(state, mask)
    explicit, implicit = model.split(state, D, RHO_F, MU, dt)
    assert np.all(explicit[mask] == 0.0)
    if name != "none":
        assert np.all(explicit[~mask] != 0.0)
    with pytest.raises(ValueError, match="dt"):
        model.split(state, D, RHO_F, MU, 2 * dt)


def test_unknown_model_and_option_messages():
    with pytest.raises(KeyError, match="did you mean 'basset'"):
        make_history_model("baset")
    with pytest.raises(KeyError, match="capacity"):
        make_history_model("reduced", capacity=10)


def test_basset_split_equals_direct_sum_and_overflow_names_capacity():
    dt, steps = 1e-4, 30
    model = make_history_model("basset", capacity=steps)
    state = model.init_state(2, dt)
    d = np.array([D, 2 * D])
    rng = np.random.default_rng(2)
    dus = rng.normal(size=(steps, 2, 3))
    for j in range(steps - 1):
        model.commit(state, dus[j], np.zeros(2), d, RHO_F, MU, dt)
    explicit, implicit = model.split(state, d, RHO_F, MU, dt)
    k = np.arange(1, steps + 1, dtype=float)
    w = 2 * (np.sqrt(k) - np.sqrt(k - 1))
    c = basset_constant(d, RHO_F, MU) / math.sqrt(dt)
    direct = c[:, None] * np.einsum("k,kpi->pi", w, dus[::-1][:steps])
    force = explicit + implicit[:, None] * dus[steps - 1]
    np.testing.assert_allclose(force, direct, rtol=1e-12)
    model.commit(state, dus[-1], np.zeros(2), d, RHO_F, MU, dt)
    with pytest.raises(ValueError, match="capacity = 30"):
        model.commit(state, dus[-1], np.zeros(2), d, RHO_F, MU, dt)


def test_mei_adrian_at_zero_re_equals_basset():
    dt = 1e-4
    models = [make_history_model(n, capacity=20) for n in ("basset", "mei-adrian")]
    states = [m.init_state(3, dt) for m in models]
    rng = np.random.default_rng(3)
    for _ in range(15):
        du = rng.normal(size=(3, 3))
        for m, s in zip(models, states):
            m.commit(s, du, np.zeros(3), D, RHO_F, MU, dt)
    (e0, i0), (e1, i1) = [m.split(s, D, RHO_F, MU, dt) for m, s in zip(models, states)]
    np.testing.assert_allclose(e1, e0, rtol=1e-14)
    np.testing.assert_allclose(i1, i0, rtol=1e-14)
    # at finite Re the Mei-Adrian kernel is weaker than Basset's
    e2, i2 = models[1].split(states[1], D, RHO_F, MU, dt, slip_speed=np.full(3, 2.0))
    assert np.all(i2 < i0)


def test_window_is_cut_at_history_time_and_ring_buffer_wraps():
    dt, cap = 1e-5, 40
    nu = MU / RHO_F
    speed = 1.0  # Re = 50, t_h/dt = 250 * (0.632/50 + 0.087)^2 = 2.48
    x = history.history_time(RHO_F * speed * D / MU, D, nu) / dt
    model = make_history_model("window", capacity=cap)
    state = model.init_state(1, dt)
    du = np.array([[1.0, 0.0, 0.0]])
    for _ in range(3 * cap):  # wraps the ring buffer twice: memory stays (1, cap, 3)
        model.commit(state, du, np.array([speed]), D, RHO_F, MU, dt)
    assert state["increments"].shape == (1, cap, 3)
    explicit, implicit = model.split(state, D, RHO_F, MU, dt)
    c = basset_constant(D, RHO_F, MU) / math.sqrt(dt)
    # constant dU: the window sum telescopes to 2 sqrt(x)
    assert explicit[0, 0] + implicit[0] == pytest.approx(c * 2 * math.sqrt(x), rel=1e-12)
    # Re -> 0: the window needs more than capacity; strict raises, default clips at capacity
    state = model.init_state(1, dt)
    for _ in range(cap + 1):
        model.commit(state, du, np.zeros(1), D, RHO_F, MU, dt)
    explicit, implicit = model.split(state, D, RHO_F, MU, dt)
    assert explicit[0, 0] + implicit[0] == pytest.approx(c * 2 * math.sqrt(cap + 1), rel=1e-12)
    strict = make_history_model("window", capacity=cap, strict=True)
    with pytest.raises(ValueError, match="capacity = 40"):
        strict.split(state, D, RHO_F, MU, dt)


# ------------------------------------------------------------------ reduced model

@pytest.mark.parametrize("sampling, quadrature", [("dissertation", "sampled"),
                                                   ("integral", "exact")])
@pytest.mark.parametrize("variant", ["shrink", "literal"])
def test_reduced_equals_basset_sum_under_constant_acceleration(variant, sampling, quadrature):
    """Inside the window: "dissertation" equals the sampled sum (eq. 3.17), "integral" the
    exactly integrated one (w_k = 2 (sqrt(k) - sqrt(k-1)), i.e. 2 K_B a sqrt(t))."""
    dt, steps, accel = 1e-4, 400, 1e-3
    full = make_history_model("basset", capacity=steps, quadrature=quadrature)
    reduced = make_history_model("reduced", variant=variant, sampling=sampling)
    states = [full.init_state(2, dt), reduced.init_state(2, dt)]
    du = np.tile([accel * dt, -0.5 * accel * dt, 0.0], (2, 1))
    th = None
    worst = 0.0
    for n in range(1, steps + 1):
        speed = np.full(2, n * accel * dt * math.sqrt(1.25))
        forces = []
        for m, s in zip((full, reduced), states):
            e, i = m.split(s, D, RHO_F, MU, dt, slip_speed=speed)
            forces.append(e + i[:, None] * du)
            m.commit(s, du, speed, D, RHO_F, MU, dt)
        worst = max(worst, np.max(np.abs(forces[1] - forces[0]) / np.abs(forces[0]).max()))
        th = states[1]["history_time"][0]
    assert steps * dt <= th  # the derivation assumption m dt <= t_h held throughout
    assert worst < 1e-12
    if sampling == "integral":  # the exact Basset force of constant acceleration
        kb = basset_constant(D, RHO_F, MU)
        assert forces[1][0, 0] == pytest.approx(2 * kb * accel * math.sqrt(steps * dt),
                                                rel=1e-12)


def test_reduced_state_is_five_numbers_and_full_models_bounded_by_capacity():
    dt = 1e-5
    reduced = make_history_model("reduced")
    state = reduced.init_state(3, dt)
    for _ in range(500):
        reduced.commit(state, np.full((3, 3), 1e-4), np.full(3, 0.5), D, RHO_F, MU, dt)
    assert reduced.state_numbers_per_particle(state) == 5
    assert sum(a.size for k, a in state.items() if k in reduced.per_particle_keys) == 15
    for name in ("basset", "mei-adrian", "window"):
        model = make_history_model(name, capacity=64)
        s = model.init_state(3, dt)
        before = model.state_numbers_per_particle(s)
        for _ in range(64):
            model.commit(s, np.ones((3, 3)), np.ones(3), D, RHO_F, MU, dt)
        assert model.state_numbers_per_particle(s) == before == 3 * 64 + 3


@pytest.mark.parametrize("sampling", ["dissertation", "integral"])
def test_reduced_window_branch_shrink_vs_literal(sampling):
    # past the window (m dt > t_h). dissertation: S <- r S (1 - 1/N_h) + dF, shrink caps r
    # at 1, F = g(N_h) S; integral: S <- S (x - 1)/m (* min(1, t_h_prev/t_h) for shrink) + dF,
    # F = 2/sqrt(x) S, x = t_h/dt real, m = the memory S holds (the previous x)
    dt = 1e-5
    nu = MU / RHO_F
    out = {}
    for variant in ("shrink", "literal"):
        model = make_history_model("reduced", variant=variant, sampling=sampling)
        state = model.init_state(1, dt)
        du = np.array([[1e-3, 0.0, 0.0]])
        for _ in range(20):  # Re = 50: t_h/dt = 2.48, window reached after 3 steps
            model.commit(state, du, np.array([1.0]), D, RHO_F, MU, dt)
        s_prev = state["sum"][0, 0]
        th_prev = state["history_time"][0]
        m_prev = state["steps"][0]
        slower = 0.9  # Re 50 -> 45: t_h grows (ratio 1.03), still m dt > t_h
        th = history.history_time(RHO_F * slower * D / MU, D, nu)
        e, i = model.split(state, D, RHO_F, MU, dt, slip_speed=np.array([slower]))
        model.commit(state, du, np.array([slower]), D, RHO_F, MU, dt)
        c = basset_constant(D, RHO_F, MU) / math.sqrt(dt)
        if sampling == "dissertation":
            length = int(th / dt)
            r = th / th_prev if variant == "literal" else 1.0
            expected_sum = r * s_prev * (1 - 1 / length) + c * du[0, 0]
            g = decay_function(length)
        else:
            length = th / dt
            assert m_prev == pytest.approx(th_prev / dt, rel=1e-14)
            r = 1.0 if variant == "literal" else th_prev / th
            expected_sum = r * s_prev * (length - 1) / m_prev + c * du[0, 0]
            g = 2 / math.sqrt(length)
        assert state["sum"][0, 0] == pytest.approx(expected_sum, rel=1e-13)
        assert e[0, 0] + i[0] * du[0, 0] == pytest.approx(g * expected_sum, rel=1e-13)
        assert state["steps"][0] == pytest.approx(length, rel=1e-14)
        out[variant] = state["sum"][0, 0]
    assert out["literal"] > out["shrink"]


def test_reduced_options_are_checked():
    with pytest.raises(ValueError, match="^sampling = 'sampled': allowed 'integral', "
                                         "'dissertation'$"):
        make_history_model("reduced", sampling="sampled")
    with pytest.raises(ValueError, match="^decay = 'fit' with sampling = 'integral'"):
        make_history_model("reduced", decay="fit")
    make_history_model("reduced", decay="fit", sampling="dissertation")


# ------------------------------------------------------------------ analytic start-up

RHO_P, GRAV = 2500.0, 9.81


def _startup_constants():
    vol = math.pi * D**3 / 6
    mp, mf = RHO_P * vol, RHO_F * vol
    return mp + 0.5 * mf, (mp - mf) * GRAV, 3 * math.pi * MU * D, basset_constant(D, RHO_F, MU)


def startup_velocity(t):
    """Analytic v(t) of the module docstring [m/s]."""
    me, w, k, kb = _startup_constants()
    b = kb * math.sqrt(math.pi)
    disc = np.sqrt(complex(b * b - 4 * me * k))
    p1, p2 = (-b + disc) / (2 * me), (-b - disc) / (2 * me)
    t = np.asarray(t, dtype=float)

    def f(a):
        return (erfcx(-a * np.sqrt(t)) - 1.0) / a

    return (w / (me * (p1 - p2)) * (f(p1) - f(p2))).real


def _integrate_startup(steps, t_end, name="basset", **options):
    """Backward Euler on (m_p + m_f/2) dv/dt = W - k v + F_H with the newest increment implicit."""
    me, w, k, _ = _startup_constants()
    dt = t_end / steps
    model = make_history_model(name, **options)
    state = model.init_state(1, dt)
    v = 0.0
    out = [0.0]
    for _ in range(steps):
        explicit, implicit = model.split(state, D, RHO_F, MU, dt)
        # slip U = -v, so dU = -dv and F_H = explicit - implicit dv
        dv = (w - k * v + explicit[0, 0]) / (me / dt + implicit[0] + k)
        v += dv
        model.commit(state, np.array([[-dv, 0.0, 0.0]]), np.array([v]), D, RHO_F, MU, dt)
        out.append(v)
    return np.linspace(0.0, t_end, steps + 1), np.array(out)


def test_analytic_startup_limits():
    me, w, k, _ = _startup_constants()
    assert startup_velocity(1e-10) == pytest.approx(w / me * 1e-10, rel=1e-3)
    assert startup_velocity(1e6) == pytest.approx(w / k, rel=1e-3)
    # the Basset force slows the approach to terminal velocity (t^-1/2 tail)
    tau = me / k
    assert startup_velocity(5 * tau) < (w / k) * (1 - math.exp(-5))


def test_basset_startup_converges_to_analytic_solution():
    me, w, k, _ = _startup_constants()
    t_end, vt = 3 * me / k, w / k
    errors = []
    sizes = (50, 100, 200, 400, 800)
    for steps in sizes:
        t, v = _integrate_startup(steps, t_end, capacity=steps)
        errors.append(np.max(np.abs(v - startup_velocity(t))) / vt)
    orders = np.log2(np.array(errors[:-1]) / np.array(errors[1:]))
    # backward Euler: first order (measured 0.94, 0.96, 0.98, 0.99); 800 steps: 5.4e-4 v_t
    assert np.all(orders > 0.9)
    assert errors[-1] < 6e-4
    # the history force matters here: without it the error is 100 times larger
    t, v = _integrate_startup(800, t_end, name="none")
    assert np.max(np.abs(v - startup_velocity(t))) / vt > 50 * errors[-1]


@pytest.mark.parametrize("diameter, dt, steps, deviation", [
    (3e-4, 1e-4, 2000, {"integral": 0.05, "dissertation": 0.015}),
    (1e-3, 2e-4, 2000, {"integral": 0.05, "dissertation": 0.015})])
def test_reduced_settling_from_rest_tracks_window_model(diameter, dt, steps, deviation):
    """Acceptance check of models.md 2.4 ("within a few per cent" of v_t): settling from rest
    (Schiller-Naumann drag, added mass, history), reduced against the full window sum
    (quadrature "exact"). A model difference, not a discretisation error: measured max
    deviations, sampling "integral" 2.90 % (Re_t = 12) and 1.33 % (Re_t = 146), the same at
    dt/4 (2.96 %, 1.35 %); sampling "dissertation" 0.76 % and 0.48 % at these steps, but
    1.74 % and 0.79 % at dt/4: its sqrt(dt) error partly cancels the model error and goes
    towards the converged 2.9 % / 1.3 % as dt falls. Without history 11-20 %."""
    from grainflow.physics.drag import drag_force_coefficient

    vol = math.pi * diameter**3 / 6
    mp, mf = RHO_P * vol, RHO_F * vol
    me, w = mp + 0.5 * mf, (mp - mf) * GRAV

    def settle(name, **options):
        model = make_history_model(name, **options)
        state = model.init_state(1, dt)
        v, out = 0.0, []
        for _ in range(steps):
            explicit, implicit = model.split(state, diameter, RHO_F, MU, dt)
            beta = drag_force_coefficient(v, diameter, RHO_F, MU)
            dv = (w - beta * v + explicit[0, 0]) / (me / dt + implicit[0] + beta)
            v += dv
            model.commit(state, np.array([[-dv, 0.0, 0.0]]), np.array([v]), diameter, RHO_F,
                         MU, dt)
            out.append(v)
        return np.array(out)

    window = settle("window", capacity=steps)
    vt = window[-1]
    assert abs(window[-1] - window[-100]) < 1e-3 * vt  # terminal velocity reached
    for sampling, tolerance in deviation.items():
        for variant in ("shrink", "literal"):
            reduced = settle("reduced", variant=variant, sampling=sampling)
            assert np.max(np.abs(reduced - window)) < tolerance * vt
    assert np.max(np.abs(settle("none") - window)) > 0.1 * vt


# ------------------------------------------------------------------ convergence in dt

def _level_time(t, v, level):
    """First time v reaches ``level`` (linear interpolation between the samples) [s]."""
    i = int(np.nonzero(v >= level)[0][0])
    return t[i - 1] + (level - v[i - 1]) / (v[i] - v[i - 1]) * (t[i] - t[i - 1])


#: settling runs of the convergence test last END_TAU tau_e (t95 = 3.0 and 4.1 tau_e)
END_TAU = 8.0


def _settling_self_changes(diameter, rho_p, sampling, per_tau):
    """Settling from rest in water with forces "all" (reduced history) in the driver, at
    dt = tau_e/N for N in ``per_tau``: max |v(dt) - v(dt/2)| / v_t and the change of the
    95 %-time t95 / tau_e between successive steps."""
    from grainflow.coupling.point_particles import ParticleInFluid, terminal_velocity

    p = ParticleInFluid(diameter, rho_p, RHO_F, MU, forces="all", history_model="reduced",
                        history_options={"sampling": sampling})
    vt = terminal_velocity(diameter, rho_p, RHO_F, MU, GRAV)
    tau_e = float(p.drag_relaxation_time(vt)[0])
    runs = []
    for n in per_tau:
        out = p.run(END_TAU * tau_e, tau_e / n)
        runs.append((out["t"], -out["velocity"][:, 0, 2] / vt))
    changes, t95 = [], []
    for (ta, va), (tb, vb) in zip(runs[:-1], runs[1:]):
        changes.append(np.max(np.abs(vb[::2] - va)))
        t95.append(abs(_level_time(ta, va, 0.95) - _level_time(tb, vb, 0.95)) / tau_e)
    return np.array(changes), np.array(t95)


@pytest.mark.parametrize("diameter, rho_p", [(1e-3, 2500.0),    # Re_t = 146, St ~ 30
                                             (3e-4, 2500.0)])   # Re_t = 12, St ~ 2.5
def test_reduced_settling_converges_first_order_in_dt(diameter, rho_p):
    """The reduced model (default sampling "integral") converges at first order in dt in a
    settling run; the dissertation's literal sampling at order 0.5 (issue 30, item 7).

    dt = tau_e/100, /200, /400, /800 (tau_e = (m_p + m_f/2)/beta(v_t)). Measured, sampling
    "integral": max |v(dt) - v(dt/2)| / v_t = 4.7e-4, 2.4e-4, 1.2e-4 (orders 0.97, 0.97;
    Re_t = 146) and 5.6e-4, 2.9e-4, 1.5e-4 (0.97, 0.98; Re_t = 12); change of t95 / tau_e
    1.2e-3, 5.8e-4, 2.9e-4 (1.01, 1.01) and 3.3e-5, 1.4e-5, 5.3e-6 (1.27, 1.38). Sampling
    "dissertation": max-change orders 0.67, 0.37 and 0.55, 0.32, t95 change 3.6e-2 and 6.4e-2
    tau_e at tau_e/100 (30 x and 2000 x the integral's). Tolerances: orders >= 0.9 (the
    dissertation's < 0.75); at tau_e/100 -> /200 the change below 2e-3 v_t (3.5-4 x the
    measured 4.7e-4 / 5.6e-4) and the t95 change below 5e-3 tau_e (4.3 x the measured
    1.2e-3)."""
    per_tau = (100, 200, 400, 800)
    changes, t95 = _settling_self_changes(diameter, rho_p, "integral", per_tau)
    orders = np.log2(changes[:-1] / changes[1:])
    t95_orders = np.log2(t95[:-1] / t95[1:])
    assert np.all(orders >= 0.9), (changes, orders)
    assert np.all(t95_orders >= 0.9), (t95, t95_orders)
    assert changes[0] < 2e-3
    assert t95[0] < 5e-3
    old, _ = _settling_self_changes(diameter, rho_p, "dissertation", per_tau[:3])
    old_order = math.log2(old[0] / old[1])
    assert old_order < 0.75, (old, old_order)
