"""Symbolic (CasADi) dynamics of a Pinocchio model.

:mod:`prr_dyn.symbolic.tree` transcribes RNEA for the kinematic tree and
derives M, C, g and the regressor Y from it by differentiation;
:mod:`prr_dyn.symbolic.reduced` adds the loop closure (Φ, K, the closure
solve) and the dynamics in actuated coordinates (T, H, C, G, Y, Slotine-Li
Y, momentum regressors); :mod:`prr_dyn.symbolic.step` the simulator's
plant step; :mod:`prr_dyn.symbolic.export` writes C code, ``.casadi``
files and a README (``prr-dyn export``). :mod:`prr_dyn.symbolic.codegen`
(one C file per function), :mod:`prr_dyn.symbolic.build` (parallel
compilation, cache, loading) and :mod:`prr_dyn.symbolic.fast` (buffered
calls) serve both, and :mod:`prr_dyn.symbolic.queries`, the compiled back
end of ``mech.state``.
"""
