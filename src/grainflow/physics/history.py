"""History (Basset) force models behind one interface (models.md 2; dissertation ch. 3).

Equations (slip U = u - v, ``dU_j = U^j - U^(j-1)``, constant step dt, age k of increment j at
step n: ``k = n - j + 1``)::

    K_B   = (3/2) d^2 sqrt(pi rho_f mu_f)                                     [kg/s^0.5]
    basset      F^n = K_B/sqrt(dt) sum_k w_k dU_(n-k+1)
                      "exact":   w_k = 2 (sqrt(k) - sqrt(k-1))  (exact integral of
                                 1/sqrt(t - tau) over each step, dU/dtau constant in a step)
                      "sampled": w_k = 1/sqrt(k)                (eq. 3.17, kernel at the older
                                 end of each step)
    mei-adrian  F^n = K_B/sqrt(dt) sum_k 2 (sqrt(k) - sqrt(k-1)) R((k - 1/2) dt) dU_(n-k+1)
                      K(s) = (4 pi s/tau_d)^-1/2 R(s) (eq. 3.15), R = K / K_Basset in (0, 1]:
                      product-midpoint rule (the s^-1/2 singularity integrated exactly, the
                      smooth ratio R at the step midpoint); R -> 1 gives "basset".
    window      as "basset", kernel cut at age t_h: "exact" w_k = 2 (sqrt(min(k, x)) -
                sqrt(k-1)) for k - 1 < x = t_h/dt (the last, partial step integrated exactly);
                "sampled" w_k = 1/sqrt(k) for k <= N_h = max(1, int(x))
                t_h = tau_d (a/Re + b)^2  (eq. 3.27), dorgan-loth: a = 0.632, b = 0.087,
                "matched": a = 0.629, b = 0.088; tau_d = d^2/nu_f; t_h = inf at Re = 0.
    reduced     F^n = g(m) S (Elghannay & Tafti 2016; flow chart fig. 3.2, see _reduced_plan)
                sampling "integral" (default): g_I(x) = 2/sqrt(x), the constant-acceleration
                mean of the "exact" weights, window L = max(1, t_h/dt) (real), first order;
                "dissertation": g(n) = (1/n) sum_(k<=n) k^-1/2 (eq. 3.26, the mean of the
                "sampled" weights), L = N_h = max(1, int(t_h/dt)), order 0.5 in dt

Interface (all models)::

    model = make_history_model(name, **options)
    state = model.init_state(n_particles, dt)            # dict of explicit per-particle arrays
    explicit, implicit = model.split(state, diameter, fluid_density, dynamic_viscosity, dt)
        # F_H^n = explicit[i] + implicit[i] * (U_i^n - U_i^(n-1))   [N], implicit >= 0 [kg/s]
    model.commit(state, slip_increment, slip_speed, diameter, fluid_density, dynamic_viscosity, dt)
    model.reset(state, mask)
    model.state_numbers_per_particle(state)

``diameter``, ``fluid_density``, ``dynamic_viscosity`` are scalars or (n,) arrays. The
Reynolds number of a step is not known before the driver solves it, so ``split`` evaluates
every Re-dependent quantity (Mei-Adrian kernel, t_h) with the last committed slip speed
|U^(n-1)| (one step lag), unless the driver passes a predicted ``slip_speed=`` to ``split``.
``commit`` then stores dU^n and, for "reduced", runs the flow chart with Re^n from its
``slip_speed``; the applied F^n and the stored S^n agree exactly whenever the same slip speed
is used in both calls. A non-zero initial slip U(0) enters as a first increment dU_1 = U(0)
(the jump is then spread over the first step; for a step change keep dt small there).

Storage: "basset" and "mei-adrian" keep every increment in a preallocated (n, capacity, 3)
buffer and raise ``ValueError`` naming ``capacity`` when a commit would overflow it. "window"
uses the same buffer as a ring: once full the oldest increment is overwritten, so the window
holds at most ``capacity`` increments (it is cut at min(t_h, capacity dt); pass
``strict=True`` to raise instead when the window would need more). "reduced" holds 5 numbers
per particle whatever the run length. No model allocates history storage per step; ``split``
returns two new (n, 3) and (n,) arrays.

Kernel-local names: ``kb`` K_B, ``c`` K_B/sqrt(dt), ``th`` history time t_h [s], ``nh`` N_h,
``m`` steps in the memory window, ``S`` stored sum of increments dF [N].
"""

import math

import numpy as np
from numba import njit

from grainflow.registry import family

from grainflow.physics.history_laws import (  # noqa: F401  (public re-exports)
    ZETA_HALF,
    HISTORY_TIME_CONSTANTS,
    basset_constant,
    inverse_sqrt_partial_sum,
    decay_function,
    decay_function_fit,
    history_time,
    mei_adrian_basset_ratio,
    mei_adrian_kernel,
    basset_kernel,
)


#: kernel discretisations of the reduced model (``ReducedHistory`` docstring)
REDUCED_SAMPLINGS = ("integral", "dissertation")


@njit(cache=True, inline="always")
def _pick(a, i):
    return a[i] if a.shape[0] > 1 else a[0]


@njit(cache=True, inline="always")
def _basset_weight(k, sampled):
    if sampled:
        return 1.0 / math.sqrt(k)
    return 2.0 * (math.sqrt(k) - math.sqrt(k - 1.0))


@njit(cache=True, inline="always")
def _window_weight(k, x, sampled):
    """Weight of age k in a window of x = t_h/dt steps (0 outside)."""
    if sampled:
        nh = 1.0 if x < 2.0 else math.floor(x)
        return 1.0 / math.sqrt(k) if k <= nh else 0.0
    if k - 1.0 >= x:
        return 0.0
    return 2.0 * (math.sqrt(min(k, x)) - math.sqrt(k - 1.0))


# ---------------------------------------------------------------- loop kernels: full models

@njit(cache=True)
def _full_split(incr, count, head, reynolds, speed, use_speed, d, rho, mu, dt, kind, sampled,
                c1, c2, tha, thb, explicit, implicit):
    """kind 0 basset, 1 mei-adrian, 2 window. Returns the number of truncated windows."""
    n, cap = incr.shape[0], incr.shape[1]
    sdt = math.sqrt(dt)
    truncated = 0
    for i in range(n):
        di, rhoi, mui = _pick(d, i), _pick(rho, i), _pick(mu, i)
        c = basset_constant(di, rhoi, mui) / sdt
        re = speed[i] * di * rhoi / mui if use_speed else reynolds[i]
        nu = mui / rhoi
        tau_d = di * di / nu
        x = history_time(re, di, nu, tha, thb) / dt if kind == 2 else 0.0
        fx = 0.0
        fy = 0.0
        fz = 0.0
        cnt = count[i]
        if kind == 2 and cnt == cap and x > cap + 1.0:
            truncated += 1
        for j in range(cnt):
            k = j + 2.0
            if kind == 0:
                w = _basset_weight(k, sampled)
            elif kind == 1:
                w = _basset_weight(k, False) * mei_adrian_basset_ratio((k - 0.5) * dt, tau_d,
                                                                       re, c1, c2)
            else:
                w = _window_weight(k, x, sampled)
                if w == 0.0:
                    break
            slot = head[i] - 1 - j
            if slot < 0:
                slot += cap
            fx += w * incr[i, slot, 0]
            fy += w * incr[i, slot, 1]
            fz += w * incr[i, slot, 2]
        if kind == 0:
            w1 = _basset_weight(1.0, sampled)
        elif kind == 1:
            w1 = 2.0 * mei_adrian_basset_ratio(0.5 * dt, tau_d, re, c1, c2)
        else:
            w1 = _window_weight(1.0, x, sampled)
        explicit[i, 0] = c * fx
        explicit[i, 1] = c * fy
        explicit[i, 2] = c * fz
        implicit[i] = c * w1
    return truncated


@njit(cache=True)
def _full_commit(incr, count, head, reynolds, du, speed, d, rho, mu, wrap):
    """Store dU^n; returns the number of particles whose buffer would overflow (no wrap)."""
    n, cap = incr.shape[0], incr.shape[1]
    overflow = 0
    for i in range(n):
        if not wrap and count[i] >= cap:
            overflow += 1
    if overflow > 0:
        return overflow
    for i in range(n):
        slot = head[i]
        incr[i, slot, 0] = du[i, 0]
        incr[i, slot, 1] = du[i, 1]
        incr[i, slot, 2] = du[i, 2]
        head[i] = slot + 1 if slot + 1 < cap else 0
        if count[i] < cap:
            count[i] += 1
        reynolds[i] = speed[i] * _pick(d, i) * _pick(rho, i) / _pick(mu, i)
    return 0


# ---------------------------------------------------------------- loop kernels: reduced model

@njit(cache=True, inline="always")
def _reduced_plan(steps, th, th_prev, dt, literal, fit, integral):
    """One step of the flow chart (fig. 3.2) as ``S_new = scale S + dF``, ``F = gval S_new``.

    Returns (scale, gval, steps_new). ``steps`` m is the length [steps] of the memory the sum
    S holds; once the window is reached it is set to the window length (the start step moves
    to n - L, "the time step from which the calculation of the history time is of interest
    is updated").

    sampling "dissertation" (``integral`` false): L = N_h = max(1, int(t_h/dt)),
    scale = r (1 - 1/N_h), r = t_h/t_h_prev ("literal") or min(1, t_h/t_h_prev) ("shrink"),
    g = g(N_h) (eq. 3.26, or the fit 3.28a), as the flow chart reads.

    sampling "integral": L = x = max(1, t_h/dt), real; the increments that slid out of the
    window are dropped from the memory S actually holds: scale = (x - 1)/m ("literal"; equal
    to r (1 - 1/x) once m is the previous window, and right also in the step the window is
    first reached, where S holds only m < x increments), times min(1, t_h_prev/t_h)
    ("shrink": no scaling up when t_h grows); g = g_I(x) = 2/sqrt(x).
    """
    m = steps + 1.0
    if m * dt <= th:
        if integral:
            return 1.0, 2.0 / math.sqrt(m), m
        k = int(m + 0.5)
        return 1.0, decay_function_fit(k) if fit else decay_function(k), m
    if integral:
        x = max(1.0, th / dt)
        scale = (x - 1.0) / steps if steps > 0.0 else 0.0
        if not literal and 0.0 < th_prev < math.inf:
            scale *= min(1.0, th_prev / th)
        return scale, 2.0 / math.sqrt(x), x
    nh = max(1, int(th / dt))
    r = th / th_prev if th_prev > 0.0 else 1.0
    if not literal:
        r = min(1.0, r)
    return (r * (1.0 - 1.0 / nh), decay_function_fit(nh) if fit else decay_function(nh),
            float(nh))


@njit(cache=True)
def _reduced_split(S, th_prev, steps, speed, use_speed, d, rho, mu, dt, tha, thb, literal, fit,
                   integral, explicit, implicit):
    n = S.shape[0]
    sdt = math.sqrt(dt)
    for i in range(n):
        di, rhoi, mui = _pick(d, i), _pick(rho, i), _pick(mu, i)
        c = basset_constant(di, rhoi, mui) / sdt
        if use_speed:
            th = history_time(speed[i] * di * rhoi / mui, di, mui / rhoi, tha, thb)
        else:
            th = th_prev[i] if th_prev[i] > 0.0 else math.inf
        scale, gval, _ = _reduced_plan(steps[i], th, th_prev[i], dt, literal, fit, integral)
        explicit[i, 0] = gval * scale * S[i, 0]
        explicit[i, 1] = gval * scale * S[i, 1]
        explicit[i, 2] = gval * scale * S[i, 2]
        implicit[i] = gval * c


@njit(cache=True)
def _reduced_commit(S, th_prev, steps, du, speed, d, rho, mu, dt, tha, thb, literal, fit,
                    integral):
    n = S.shape[0]
    sdt = math.sqrt(dt)
    for i in range(n):
        di, rhoi, mui = _pick(d, i), _pick(rho, i), _pick(mu, i)
        c = basset_constant(di, rhoi, mui) / sdt
        th = history_time(speed[i] * di * rhoi / mui, di, mui / rhoi, tha, thb)
        scale, _, m = _reduced_plan(steps[i], th, th_prev[i], dt, literal, fit, integral)
        S[i, 0] = scale * S[i, 0] + c * du[i, 0]
        S[i, 1] = scale * S[i, 1] + c * du[i, 1]
        S[i, 2] = scale * S[i, 2] + c * du[i, 2]
        steps[i] = m
        th_prev[i] = th


# ---------------------------------------------------------------- Python launchers

def _field(value, n, name):
    a = np.asarray(value, dtype=np.float64)
    if a.ndim == 0 or a.shape == (1,):
        return np.ascontiguousarray(a.reshape(1))
    if a.shape != (n,):
        raise ValueError(f"{name} must be a scalar or have shape ({n},), got {a.shape}")
    return np.ascontiguousarray(a)


def _vectors(value, n, name):
    a = np.ascontiguousarray(value, dtype=np.float64)
    if a.shape != (n, 3):
        raise ValueError(f"{name} must have shape ({n}, 3), got {a.shape}")
    return a


def _speeds(value, n):
    a = _field(value, n, "slip_speed")
    return np.full(n, a[0]) if a.shape[0] != n else a


def _check_dt(state, dt):
    if abs(dt - state["dt"][0]) > 1e-12 * state["dt"][0]:
        raise ValueError(f"dt = {dt} s differs from the dt = {state['dt'][0]} s the history "
                         "state was built with; history sums assume a constant step")


def _n(state):
    return int(state["n_particles"][0])


class HistoryModel:
    """Base of the history models: the interface documented in the module docstring."""

    name = "base"
    #: per-particle arrays (their per-particle size counts in state_numbers_per_particle)
    per_particle_keys = ()

    def init_state(self, n_particles, dt):
        """Fresh state for ``n_particles`` at a constant step ``dt`` [s]."""
        if dt <= 0.0:
            raise ValueError(f"dt = {dt} s: must be > 0")
        return {"dt": np.array([float(dt)]), "n_particles": np.array([int(n_particles)])}

    def state_numbers_per_particle(self, state):
        """Number of floats (or ints) the state holds per particle."""
        return int(sum(state[k][0].size for k in self.per_particle_keys))

    def _inputs(self, state, diameter, fluid_density, dynamic_viscosity, dt):
        _check_dt(state, dt)
        n = _n(state)
        return (n, _field(diameter, n, "diameter"), _field(fluid_density, n, "fluid_density"),
                _field(dynamic_viscosity, n, "dynamic_viscosity"))

    def _speed(self, slip_speed, n):
        if slip_speed is None:
            return np.zeros(n), False
        return _speeds(slip_speed, n), True


class NoHistory(HistoryModel):
    """No history force: ``F_H = 0``."""

    name = "none"

    def split(self, state, diameter, fluid_density, dynamic_viscosity, dt, slip_speed=None):
        _check_dt(state, dt)
        n = _n(state)
        return np.zeros((n, 3)), np.zeros(n)

    def commit(self, state, slip_increment, slip_speed, diameter, fluid_density,
               dynamic_viscosity, dt):
        pass

    def reset(self, state, mask):
        pass


class _FullHistory(HistoryModel):
    """Stored-increment models (basset, mei-adrian, window) on an (n, capacity, 3) buffer."""

    kind = 0
    wrap = False
    per_particle_keys = ("increments", "count", "head", "reynolds")

    def __init__(self, capacity=1000, quadrature="exact", c1=2.0, c2=0.105,
                 history_time="dorgan-loth", strict=False):
        if int(capacity) < 1:
            raise ValueError(f"capacity = {capacity}: must be >= 1 (stored increments)")
        if quadrature not in ("exact", "sampled"):
            raise ValueError(f"quadrature = {quadrature!r}: allowed 'exact', 'sampled'")
        if history_time not in HISTORY_TIME_CONSTANTS:
            raise ValueError(f"history_time = {history_time!r}: allowed "
                             f"{', '.join(HISTORY_TIME_CONSTANTS)}")
        self.capacity = int(capacity)
        self.quadrature = quadrature
        self.c1, self.c2 = float(c1), float(c2)
        self.history_time = history_time
        self.strict = bool(strict)

    def init_state(self, n_particles, dt):
        state = super().init_state(n_particles, dt)
        state["increments"] = np.zeros((n_particles, self.capacity, 3))
        state["count"] = np.zeros(n_particles, dtype=np.int64)
        state["head"] = np.zeros(n_particles, dtype=np.int64)
        state["reynolds"] = np.zeros(n_particles)
        return state

    def split(self, state, diameter, fluid_density, dynamic_viscosity, dt, slip_speed=None):
        n, d, rho, mu = self._inputs(state, diameter, fluid_density, dynamic_viscosity, dt)
        speed, use_speed = self._speed(slip_speed, n)
        explicit = np.empty((n, 3))
        implicit = np.empty(n)
        a, b = HISTORY_TIME_CONSTANTS[self.history_time]
        truncated = _full_split(state["increments"], state["count"], state["head"],
                                state["reynolds"], speed, use_speed, d, rho, mu, float(dt),
                                self.kind, self.quadrature == "sampled", self.c1, self.c2,
                                a, b, explicit, implicit)
        if truncated and self.strict:
            raise ValueError(f"{self.name}: the history window of {truncated} particle(s) "
                             f"needs more than capacity = {self.capacity} increments")
        return explicit, implicit

    def commit(self, state, slip_increment, slip_speed, diameter, fluid_density,
               dynamic_viscosity, dt):
        n, d, rho, mu = self._inputs(state, diameter, fluid_density, dynamic_viscosity, dt)
        du = _vectors(slip_increment, n, "slip_increment")
        speed = _speeds(slip_speed, n)
        overflow = _full_commit(state["increments"], state["count"], state["head"],
                                state["reynolds"], du, speed, d, rho, mu, self.wrap)
        if overflow:
            raise ValueError(f"{self.name}: history buffer full for {overflow} particle(s): "
                             f"capacity = {self.capacity} increments; raise capacity to at "
                             "least the number of steps of the run")

    def reset(self, state, mask):
        mask = np.asarray(mask, dtype=bool)
        state["count"][mask] = 0
        state["head"][mask] = 0
        state["increments"][mask] = 0.0
        state["reynolds"][mask] = 0.0


class BassetHistory(_FullHistory):
    """Full Basset integral (models.md 2.1; Basset 1888), every increment stored.

    Options: ``capacity`` (max stored increments), ``quadrature`` "exact" (default, w_k =
    2(sqrt k - sqrt(k-1)), converges to the integral) or "sampled" (w_k = k^-1/2, eq. 3.17).
    Implicit weight ``K_B w_1 / sqrt(dt)``. O(n) work and 3n floats per particle at step n.
    """

    name = "basset"
    kind = 0


class MeiAdrianHistory(_FullHistory):
    """Full finite-Re kernel of Mei & Adrian (1992) in the Dorgan-Loth form (models.md 2.2).

    Options: ``capacity``, ``c1`` = 2.0, ``c2`` = 0.105 (Dorgan-Loth: 2.5, 0.2). The kernel
    uses one Re per particle (the last committed, or ``split(slip_speed=...)``) for all ages;
    weights by the product-midpoint rule of the module docstring.
    """

    name = "mei-adrian"
    kind = 1


class WindowHistory(_FullHistory):
    """Basset kernel over the last t_h only (Dorgan & Loth 2007; models.md 2.3).

    Options: ``capacity`` (ring buffer size: the window holds at most this many increments;
    older ones are overwritten), ``history_time`` "dorgan-loth" (0.632, 0.087) or "matched"
    (0.629, 0.088), ``quadrature`` "exact" (partial last step integrated exactly) or "sampled",
    ``strict`` (raise when t_h/dt exceeds capacity with a full buffer).
    """

    name = "window"
    kind = 2
    wrap = True


class ReducedHistory(HistoryModel):
    """Reduced-order model with the decay function (Elghannay & Tafti 2016; models.md 2.4).

    Per step (fig. 3.2): dF = K_B dU/sqrt(dt) [N]; t_h from Re^n (eq. 3.27) [s]; m = m + 1;
    if m dt <= t_h: S += dF, F = g(m) S; else S *= r, S -= S/L, S += dF, F = g(L) S, m = L,
    with the window length L [steps] and r = min(1, t_h/t_h_prev) ("shrink", default) or
    t_h/t_h_prev ("literal"), r = 1 while t_h_prev is unset. With sampling "integral" the
    product r (1 - 1/L) is taken as (L - 1)/m (the share of the memory S holds that is still
    inside the window; the same once m is the previous window), times min(1, t_h_prev/t_h)
    for "shrink" (``_reduced_plan``).

    ``sampling`` fixes how the Basset kernel K_B/sqrt(s) is discretised (and so g and L):

    ``"integral"`` (default)
        kernel integrated exactly over each step with dU/dt constant in it, the weights
        w_k = 2 (sqrt(k) - sqrt(k-1)) of ``basset`` (quadrature "exact"); their
        constant-acceleration mean is g_I(x) = (1/x) sum_(k<=x) w_k = 2/sqrt(x), and the window
        length is the real L = max(1, t_h/dt). Under constant acceleration and m dt <= t_h,
        F = 2 K_B (dU/dt) sqrt(m dt), the exact Basset force. First order in dt (the settling
        tests measure 0.96-1.02).
    ``"dissertation"``
        the dissertation's literal sampling: kernel at the older end of each step (eq. 3.17,
        w_k = k^-1/2), g(n) = (1/n) sum_(k<=n) k^-1/2 (eq. 3.26; ``decay`` "exact" or the fit
        eq. 3.28a) and L = N_h = max(1, int(t_h/dt)). Equals the sampled Basset sum exactly
        under constant acceleration and m dt <= t_h, but sum_(k<=n) k^-1/2 = 2 sqrt(n) +
        zeta(1/2) + ... under-integrates the s^-1/2 singularity by 1.46 K_B (dU/dt) sqrt(dt)
        at every step, so it converges in dt at order 0.5 only (0.33-0.60 in the settling
        cases; docs/physics/point-forces.md).

    State: S (3) [N], t_h_prev (1) [s], m (1) [steps, real] = 5 numbers per particle.

    Options: ``sampling`` "integral" | "dissertation", ``variant`` "shrink" | "literal",
    ``decay`` "exact" | "fit" (eq. 3.28a; "fit" only with sampling "dissertation", it is a fit
    of eq. 3.26), ``history_time`` "dorgan-loth" | "matched". Implicit weight
    ``g K_B / sqrt(dt)`` [kg/s].
    """

    name = "reduced"
    per_particle_keys = ("sum", "history_time", "steps")

    def __init__(self, variant="shrink", decay="exact", history_time="dorgan-loth",
                 sampling="integral"):
        if variant not in ("shrink", "literal"):
            raise ValueError(f"variant = {variant!r}: allowed 'shrink', 'literal'")
        if decay not in ("exact", "fit"):
            raise ValueError(f"decay = {decay!r}: allowed 'exact', 'fit'")
        if history_time not in HISTORY_TIME_CONSTANTS:
            raise ValueError(f"history_time = {history_time!r}: allowed "
                             f"{', '.join(HISTORY_TIME_CONSTANTS)}")
        if sampling not in REDUCED_SAMPLINGS:
            raise ValueError(f"sampling = {sampling!r}: allowed "
                             f"{', '.join(repr(s) for s in REDUCED_SAMPLINGS)}")
        if decay == "fit" and sampling != "dissertation":
            raise ValueError(f"decay = 'fit' with sampling = {sampling!r}: allowed only with "
                             "sampling = 'dissertation' (eq. 3.28a fits the sampled g(n))")
        self.variant, self.decay, self.history_time = variant, decay, history_time
        self.sampling = sampling

    def _flags(self):
        a, b = HISTORY_TIME_CONSTANTS[self.history_time]
        return a, b, self.variant == "literal", self.decay == "fit", \
            self.sampling == "integral"

    def init_state(self, n_particles, dt):
        state = super().init_state(n_particles, dt)
        state["sum"] = np.zeros((n_particles, 3))
        state["history_time"] = np.zeros(n_particles)  # 0: not set yet
        state["steps"] = np.zeros(n_particles)  # m [steps], real with sampling "integral"
        return state

    def split(self, state, diameter, fluid_density, dynamic_viscosity, dt, slip_speed=None):
        n, d, rho, mu = self._inputs(state, diameter, fluid_density, dynamic_viscosity, dt)
        speed, use_speed = self._speed(slip_speed, n)
        explicit = np.empty((n, 3))
        implicit = np.empty(n)
        _reduced_split(state["sum"], state["history_time"], state["steps"], speed, use_speed,
                       d, rho, mu, float(dt), *self._flags(), explicit, implicit)
        return explicit, implicit

    def commit(self, state, slip_increment, slip_speed, diameter, fluid_density,
               dynamic_viscosity, dt):
        n, d, rho, mu = self._inputs(state, diameter, fluid_density, dynamic_viscosity, dt)
        du = _vectors(slip_increment, n, "slip_increment")
        speed = _speeds(slip_speed, n)
        _reduced_commit(state["sum"], state["history_time"], state["steps"], du, speed,
                        d, rho, mu, float(dt), *self._flags())

    def reset(self, state, mask):
        mask = np.asarray(mask, dtype=bool)
        state["sum"][mask] = 0.0
        state["history_time"][mask] = 0.0
        state["steps"][mask] = 0


HISTORY_MODELS = family("history_model")
HISTORY_MODELS.register("none", NoHistory, "no history force")
HISTORY_MODELS.register("basset", BassetHistory,
                        "full Basset integral, all increments stored (options: capacity, "
                        "quadrature)")
HISTORY_MODELS.register("mei-adrian", MeiAdrianHistory,
                        "full finite-Re Mei-Adrian kernel (options: capacity, c1, c2)")
HISTORY_MODELS.register("window", WindowHistory,
                        "Basset kernel over the last t_h, ring buffer (options: capacity, "
                        "history_time, quadrature, strict)")
HISTORY_MODELS.register("reduced", ReducedHistory,
                        "5-number decay-function model (options: sampling, variant, decay, "
                        "history_time)")

#: the history models that store every increment (their ``capacity`` bounds the run length)
FULL_HISTORY_MODELS = ("basset", "mei-adrian", "window")

_OPTIONS = {"none": (), "basset": ("capacity", "quadrature"),
            "mei-adrian": ("capacity", "c1", "c2"),
            "window": ("capacity", "history_time", "quadrature", "strict"),
            "reduced": ("variant", "decay", "history_time", "sampling")}


def make_history_model(name, **options):
    """Build the history model registered as ``name`` with its options.

    Parameters
    ----------
    name : str
        One of ``HISTORY_MODELS.names()``: "none", "basset", "mei-adrian", "window", "reduced".
    **options
        Per model: basset (capacity=1000, quadrature="exact"), mei-adrian (capacity, c1=2.0,
        c2=0.105), window (capacity, history_time="dorgan-loth", quadrature, strict=False),
        reduced (variant="shrink", decay="exact", history_time="dorgan-loth",
        sampling="integral"; "dissertation" is the literal eq. 3.17/3.26 sampling).
    """
    cls = HISTORY_MODELS.get(name, key="history_model")
    allowed = _OPTIONS[name]
    for key in options:
        if key not in allowed:
            raise KeyError(f"{key!r}: not an option of history model {name!r}; allowed: "
                           f"{', '.join(allowed) or 'none'}")
    return cls(**options)


def history_force_for_prescribed_slip(model, slip, diameter, fluid_density, dynamic_viscosity,
                                      dt):
    """History force [N] on one particle whose slip along one axis is prescribed.

    ``slip`` holds U^0 ... U^n [m/s] (the motion is known, so nothing is solved); returns
    F_H^0 ... F_H^n with F_H^0 = 0, each step through ``split``/``commit`` with the exact
    slip speed of that step.
    """
    slip = np.asarray(slip, dtype=np.float64)
    state = model.init_state(1, dt)
    force = np.zeros(slip.size)
    increment = np.zeros((1, 3))
    for k in range(1, slip.size):
        speed = np.array([abs(slip[k])])
        explicit, implicit = model.split(state, diameter, fluid_density, dynamic_viscosity, dt,
                                         slip_speed=speed)
        increment[0, 0] = slip[k] - slip[k - 1]
        force[k] = explicit[0, 0] + implicit[0] * increment[0, 0]
        model.commit(state, increment, speed, diameter, fluid_density, dynamic_viscosity, dt)
    return force
