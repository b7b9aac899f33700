"""Convex synchronized (C-S) control, thesis ch. 6 and Appendix B.

Modules (each cites its equations):

* :mod:`.sync_error`: ε̄ = S e (6.15)-(6.17), ē* = (I + σS)e (6.19), ρ from (4.4);
* :mod:`.statespace`: state-space systems, LFT, minimal realization, Tustin;
* :mod:`.samples`: the augmented feedback-linearized plant (6.62) and the PD
  sample loops (6.23)-(6.43), T* (6.67);
* :mod:`.hinf`: the H∞ norm (Hamiltonian level set, Bruinsma-Steinbuch);
* :mod:`.mismatch`: the perturbation ς (6.47)-(6.49) and M* (6.84) over the
  workspace and a parameter box;
* :mod:`.specs`: PPA, ST (band form), R = ‖T*‖∞ ≤ 1/M* (6.85);
* :mod:`.lp`: the LP (6.6), infeasibility certificate, (6.7) as a diagnostic;
* :mod:`.youla`: K̄* via Q* = Σλᵢ Qᵢ (replaces the uncomputable (6.9));
* :mod:`.design`: the ch6-step design; :mod:`.controller`: ``--controller cs``.
"""
