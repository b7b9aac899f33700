"""Symbolic (CasADi) dynamics of a Pinocchio model.

:mod:`prr_dyn.symbolic.tree` transcribes RNEA for the kinematic tree and
derives M, C, g and the regressor Y from it by differentiation;
:mod:`prr_dyn.symbolic.reduced` adds the loop closure (Φ, K, the closure
solve) and the dynamics in actuated coordinates (T, H, C, G, Y, Slotine-Li
Y, momentum regressors); :mod:`prr_dyn.symbolic.export` writes C code,
``.casadi`` files and a README, and builds and caches a compiled library
(``prr-dyn export``); :mod:`prr_dyn.symbolic.queries` is the compiled back
end of ``mech.state`` and the dynamics functions (reached lazily from
:mod:`prr_dyn.model.backend`).
"""
