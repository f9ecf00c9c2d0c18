"""Contact laws: normal, tangential (models A-D) and rolling resistance, with registries."""

from grainflow.registry import family
from grainflow.physics.contact import normal, rolling, tangential

NORMAL_LAWS = family("normal_model")
NORMAL_LAWS.register("linear", normal.linear_spring_dashpot,
                     "linear spring-dashpot, k_n delta + eta v_n (models.md 4.1)")
NORMAL_LAWS.register("hertz", normal.hertz,
                     "Hertz with Tsuji viscoelastic damping; needs youngs_modulus")

TANGENTIAL_LAWS = family("tangential_model")
TANGENTIAL_LAWS.register("A", tangential.model_a,
                         "stored spring with slider, spring not truncated (Cundall-Strack)")
TANGENTIAL_LAWS.register("A-limited", tangential.model_a_limited,
                         "model A with the spring truncated at f|F_n|/k_t")
TANGENTIAL_LAWS.register("B", tangential.model_b,
                         "Mindlin stiffness 8 G* sqrt(R* delta_n), truncated; needs youngs_modulus")
TANGENTIAL_LAWS.register("C", tangential.model_c,
                         "no state: F_t = -(k_t t_c + eta_t) v_t, capped")
TANGENTIAL_LAWS.register("D", tangential.model_d,
                         "no spring: F_t = -lambda |F_n| t0, Maw-Barber-Fawcett impulse ratio")
TANGENTIAL_LAWS.register("mindlin-incremental", tangential.mindlin_incremental,
                         "incremental no-slip Mindlin force dF = -8 G* sqrt(R* delta_n) v_t dt, "
                         "scaled with the contact radius on unloading, capped; needs "
                         "youngs_modulus")

#: sign each contact-state component (s0, s1, s2) takes when a pair's order is reversed
#: (the neighbour lists move a pair to its partner's row when a particle crosses a cell
#: face): the spring of A, A-limited and B is the displacement of one contact point against
#: the other (odd), C has no state, D stores an impulse ratio and a flag (even), the
#: incremental Mindlin law the elastic force on the pair's first particle (odd)
TANGENTIAL_STATE_PARITY = {"A": (-1.0, -1.0, -1.0), "A-limited": (-1.0, -1.0, -1.0),
                           "B": (-1.0, -1.0, -1.0), "C": (1.0, 1.0, 1.0),
                           "D": (1.0, 1.0, 1.0), "mindlin-incremental": (-1.0, -1.0, -1.0)}

ROLLING_LAWS = family("rolling_model")
ROLLING_LAWS.register("none", rolling.no_rolling_resistance, "no rolling resistance")
ROLLING_LAWS.register("constant_torque", rolling.constant_torque,
                      "M = -mu_r R* |F_n| w/|w| (Ai et al. 2011 model A)")

#: models that need youngs_modulus > 0 on every material
NEEDS_ELASTIC_MODULI = {"hertz", "B", "mindlin-incremental"}

#: tangential models whose stiffness is the constant ``tangential_stiffness`` k_t [N/m] (with
#: the Hertz law it must be set, > 0: its default, the linear normal stiffness, means
#: nothing there); B and mindlin-incremental take 8 G* sqrt(R* delta_n), D has no spring
CONSTANT_STIFFNESS_MODELS = ("A", "A-limited", "C")
