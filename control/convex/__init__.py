"""Convex synchronized (C-S) control, thesis ch. 6 and Appendix B.

Modules (each cites its equations):

* :mod:`.sync_error`: ε̄ = S e (6.15)-(6.17), ē* = (I + σS)e (6.19), ρ from (4.4);
* :mod:`.statespace`: continuous and discrete state-space systems, LFT,
  minimal realization, Tustin;
* :mod:`.sampled`: the augmented plant of the 1 kHz loop that runs (ZOH,
  held feed-forward, velocity estimator);
* :mod:`.samples`: the augmented feedback-linearized plant (6.62) and the PD
  sample loops (6.23)-(6.43), T* (6.67);
* :mod:`.hinf`: the H∞ norm (Hamiltonian level set, Bruinsma-Steinbuch;
  discrete systems through the bilinear map);
* :mod:`.mismatch`: the perturbation ς (6.47)-(6.49) and M* (6.84) over the
  workspace and a parameter box;
* :mod:`.specs`: PPA, ST (band form), R = ‖T*‖∞ ≤ 1/M* (6.85);
* :mod:`.lp`: the LP (6.6), infeasibility certificate, (6.7) as a diagnostic;
* :mod:`.multimodel`: the 1 kHz design's LP, PPA and ST on every plant's loop;
* :mod:`.youla`: K̄* via Q* = Σλᵢ Qᵢ (replaces the uncomputable (6.9));
* :mod:`.search`: the rule that picks the sample controllers;
* :mod:`.inputs`: what the design reads of a mechanism and an experiment
  (ρ of the design step, the parameter box, the workspace sample of M*, the
  payload, the bounds and their scaling), derived from any mechanism's
  model (the thesis's P-R-R presets: :mod:`prr_dyn.thesis.ch6_inputs`);
* :mod:`.design`: the design (on the 1 kHz loop; the continuous one as a
  diagnostic); :mod:`.controller`: ``--controller cs``;
* :mod:`.robustness`: the verdict on a run over the parameter box (the runs
  and the run report simulate, above this layer:
  :mod:`prr_dyn.simulation.cs_report`).
"""
