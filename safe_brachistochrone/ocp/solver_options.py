"""The option tables of the NLP solvers, one per :class:`~.modes.SolverProfile`.

IPOPT with MUMPS for the cold solve and its warm variant; CasADi's ``sqpmethod``
with OSQP as its QP solver for the re-solve (the reasons for the settings and
their measured effect are in the Section IV page of the docs).
"""

from __future__ import annotations

from safe_brachistochrone.ocp.modes import SolverProfile


def ipopt_options(
    profile: SolverProfile,
    tol: float,
    pivtol: float | None = None,
    monotone: bool = False,
    never_monotone: bool = False,
) -> dict:
    """IPOPT's options for a cold (``IPOPT``), warm (``IPOPT_WARM``) or primal
    (``IPOPT_PRIMAL``) start, tolerance ``tol``, MUMPS's pivot tolerance ``pivtol``
    (``None``: MUMPS's default, 1e-6); ``monotone``: the barrier parameter of a cold or
    primal start decreases monotonically (Fiacco-McCormick) instead of adaptively;
    ``never_monotone``: the adaptive barrier of a cold start never falls back to the
    monotone mode (``adaptive_mu_globalization``). Measured on the one joint (the
    issue's two joints and six seeded problems of the benchmark's family at ``N = 50,
    200, 400``, one core): 12.3 s in all against 14.3 s, the worst solve 1.12 s against
    1.27 s, every ``T`` the same to seven digits; the issue's fixed joint at ``N = 400``
    in 24 iterations instead of 45."""
    ipopt = {
        "print_level": 0,
        "sb": "yes",
        "tol": tol,
        "max_iter": 3000,
        "acceptable_iter": 0,
    }
    if pivtol is not None:
        ipopt["mumps_pivtol"] = pivtol
    if profile is not SolverProfile.IPOPT_WARM:
        ipopt["mu_strategy"] = "monotone" if monotone else "adaptive"
    if never_monotone and not monotone and profile is SolverProfile.IPOPT:
        ipopt["adaptive_mu_globalization"] = "never-monotone-mode"
    if profile is SolverProfile.IPOPT_PRIMAL:
        # From a converged coarser mesh the default start (barrier 0.1, the point pushed
        # 1 % into its bounds) undid the solution: 152 iterations on the finer mesh of a
        # seeded arm motion where these took 49, to the same T within 1e-5.
        ipopt |= {"mu_init": 1e-5, "bound_push": 1e-6, "bound_frac": 1e-6}
    elif profile is SolverProfile.IPOPT_WARM:  # from the given primal-dual point
        ipopt |= {
            "warm_start_init_point": "yes",
            "mu_init": 1e-6,
            "warm_start_bound_push": 1e-9,
            "warm_start_mult_bound_push": 1e-9,
        }
    return ipopt


def sqp_options(profile: SolverProfile, expand: bool) -> dict:
    """``sqpmethod``'s options with OSQP: 20 steps (``SQP``) or 4 without polishing (``SQP_FAST``).

    The exact Hessian is regularised to positive definite (OSQP needs a convex QP);
    primal tolerance 1e-5 and dual tolerance 1e-3 of the scaled problem.
    """
    fast = profile is SolverProfile.SQP_FAST
    return {
        "expand": expand,
        "print_time": False,
        "print_header": False,
        "print_iteration": False,
        "print_status": False,
        "qpsol": "osqp",
        "convexify_strategy": "regularize",
        "max_iter": 4 if fast else 20,
        "tol_pr": 1e-5,
        "tol_du": 1e-3,
        "error_on_fail": False,
        "qpsol_options": {
            "error_on_fail": False,
            "print_time": False,
            "warm_start_primal": True,
            "warm_start_dual": True,
            "osqp": {
                "verbose": False,
                "eps_abs": 1e-5,
                "eps_rel": 1e-5,
                "max_iter": 4000,
                "polish": not fast,
            },
        },
    }


def nlpsol_options(
    profile: SolverProfile,
    tol: float,
    expand: bool,
    pivtol: float | None = None,
    monotone: bool = False,
    never_monotone: bool = False,
) -> dict:
    """The options of ``casadi.nlpsol`` for ``profile``; ``expand`` turns the MX graph into SX;
    ``pivtol`` is MUMPS's pivot tolerance, ``monotone`` and ``never_monotone`` the barrier
    strategy for IPOPT (:func:`ipopt_options`)."""
    if profile.plugin == "ipopt":
        return {
            "expand": expand,
            "print_time": False,
            "ipopt": ipopt_options(profile, tol, pivtol, monotone, never_monotone),
        }
    return sqp_options(profile, expand)


def plant_options(
    profile: SolverProfile, tol: float, expand: bool, collocation: bool, never_monotone: bool
) -> dict:
    """:func:`nlpsol_options` for the arm's collocation or the one joint's multiple shooting.

    MUMPS's pivot tolerance: 1e-2 for the arm's collocation (at the default 1e-6 IPOPT
    crawled for thousands of iterations); the default for the one joint (1e-2 made each
    of its iterations 10 times slower). The arm's cold solve with a monotone barrier: the
    adaptive one took 116 iterations where the monotone took 36, to the same T, on a
    seeded motion of the arm. ``never_monotone``: the adaptive barrier never falls back
    to the monotone mode (:func:`ipopt_options`), set for the one joint at fixed
    stiffness: with variable stiffness it was seen to end a fast-family problem of the
    tests 2.3e-6 over its stiffness-rate bound (the re-check allows 1e-6), which the
    previous options met.
    """
    pivtol = 1e-2 if collocation else None
    return nlpsol_options(profile, tol, expand, pivtol, collocation, never_monotone)
