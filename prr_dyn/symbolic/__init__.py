"""Symbolic (CasADi) dynamics of a Pinocchio model.

:mod:`prr_dyn.symbolic.tree` transcribes RNEA for the kinematic tree and
derives M, C, g and the regressor Y from it by differentiation.
"""
