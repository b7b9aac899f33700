"""Convex specifications of the C-S design (ch. 6.4) as functionals of a
closed loop; the robustness bound M* (6.84)-(6.85) they use is in
:mod:`.mismatch` (its names are importable from here too).

Every specification is φ(H̄) ≤ α with φ convex in the closed loop H̄ (6.1),
so that Jensen's inequality φ(Σλᵢ H̄ᵢ) ≤ Σλᵢ φ(H̄ᵢ) holds and the LP (6.6)
applies. Values are ratios or lengths (never dB, which is not convex); dB is
for display only.

The test signal (what the linear loop is driven by)
----------------------------------------------------
With the exact feedforward q̈^d of (6.21) the nominal loop tracks a consistent
reference (g = N r) exactly, for every sample and every combination (each
H̄ᵢ maps it to p = g and Σλᵢ = 1). The error therefore comes only from the
perturbation ς of (6.49): along the reference, to first order (e, v ≈ 0),

    ς(t) = (H_p⁻¹ Ĥ − I) q̈^d − H_p⁻¹ η,   η = (C_p − Ĉ) q̇^d + G_p − Ĝ + B q̇^d

(the explicit form of (6.47)-(6.48); the thesis's I − HĤ⁻¹ has its factors in
the wrong order), with the *plant*'s H_p, C_p, G_p and drive damping B and
the *controller model*'s Ĥ, Ĉ, Ĝ (:mod:`prr_dyn.simulation.simulator`'s defaults: the
model has the armature but not the damping). ς is a fixed signal of the
reference, so e = E ς with E = H̄_{qς} (:func:`samples.error_map`) is linear
in H̄. It is simulated exactly (first-order hold of ς between the 1 kHz
samples of the reference).

Specifications
--------------
* ``PPA`` (percent path accuracy, ch. 6.4): the platform position error
  through the *linearized* task map, Δx(t) = J_x(q^d(t)) e(t), J_x = J_p⁻¹
  (4.7), as a percentage of the commanded translation:
  φ_PPA = 100 · max_t ‖Δx_xy(t)‖₂ / ‖x_end − x_start‖₂  [%] (on any
  mechanism Δx_xy is the positional task rows and the denominator the
  design step's translation, :class:`~.inputs.CSDesignInputs`). A maximum of
  norms of linear maps of H̄: convex.
* ``ST`` (settling, docs/departures.md §8): settling time is only quasi-convex;
  the convex form is "the error is within the band after T":
  φ_ST = max_{t ≥ t_f + T} ‖Δx_xy(t)‖₂ [m] ≤ band, t_f the end of the motion.
  The settling time in seconds (first time after t_f from which the error
  stays in the band) is reported for display.
* ``R`` (robustness, (6.85)): φ_R = ‖T*‖∞ (ratio; H∞ norm by the
  Hamiltonian level-set algorithm, :mod:`.hinf`) ≤ 1/M*, M* = max(1 − L, U − 1)
  (6.84), L, U the extreme eigenvalues of H_p⁻¹Ĥ over the workspace and the
  parameter box (:func:`mismatch_bound`). H_p⁻¹Ĥ is similar to the symmetric
  H_p^{-1/2} Ĥ H_p^{-1/2}: its eigenvalues are real and positive, and M* is
  exactly the gain of Δ = H_p⁻¹Ĥ − I in the H_p-weighted norm (the small-gain
  argument (6.73)-(6.78) holds in that norm).

The loop that runs (the discrete design)
---------------------------------------
The 1 kHz loop of :mod:`.controller` differs from the continuous loop above
in three ways, all linear and known in advance: the drive holds τ_k, hence
q̈^d_k, over [t_k, t_{k+1}) (the feed-forward is the interval's mean
acceleration ā_k, the reference's part r_k it does not reproduce enters as
a known input); ė is the low-passed backward difference of e (the
estimator's lag); the controller is a discrete system at 1 kHz. The plant
of :mod:`.sampled` holds all three exactly at the samples, so a problem
built with ``discrete=True`` evaluates PPA and ST on the discrete closed
loop driven by (r_k, ς_k), with ς_k from ā_k, and R = ‖T*‖∞ of the discrete
T* (ς_k held → v_k, :mod:`.hinf` on the unit circle). Every functional is
still convex in the (discrete) closed loop, so the LP (6.6) and Jensen apply
unchanged. :func:`sampled_data_values` evaluates any discrete controller
(e.g. the continuous design's Tustin discretization) on that loop.

Robust test signals (``cases``)
-------------------------------
``cases`` adds test signals ς of other plants (the vertices of the
parameter box and the payload, :func:`~.mismatch.box_plants`), each with the
controller model's armature equal to the plant's (the model knows its drive,
not the masses). The specifications named in ``robust`` (PPA, ST or both)
are then the maxima over the nominal signal and every case: a maximum of
convex functionals, still convex (the discrete design makes both robust
and imposes them case by case and sample by sample, :mod:`.multimodel`,
with :meth:`SpecProblem.case_errors` and :meth:`SpecProblem.pointwise_bounds`).
ς of a case is to
first order: its (H_p⁻¹Ĥ − I)v part (a few % of v for mass errors) is left out.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from prr_dyn.errors import InputValueError

from .hinf import hinf_norm
from .mismatch import (
    Dynamics,
    MismatchBound,
    ParameterBox,
    PlantParameters,
    box_plants,
    mismatch_bound,
    perturbation_signal,
    perturbation_signals,
    run_mismatch,
    workspace_poses,
)
from .noise import EncoderNoise, cross_gram, impulse_responses
from .noise import worst as noise_worst
from .sampled import discrete_plant, reference_residual
from .samples import T_star, error_map
from .statespace import DiscreteStateSpace, StateSpace, lft

__all__ = ["SPEC_NAMES", "SPEC_UNITS", "SpecProblem", "sampled_data_values",
           "settling_time", "problem_for",
           # from .mismatch, importable from here too
           "Dynamics", "MismatchBound", "ParameterBox", "PlantParameters", "box_plants", "mismatch_bound",
           "perturbation_signal", "perturbation_signals", "run_mismatch", "workspace_poses"]

SPEC_NAMES = ("PPA", "ST", "R")
SPEC_UNITS = {"PPA": "%", "ST": "m", "R": "ratio"}


# --------------------------------------------------------------------------
# the specifications
# --------------------------------------------------------------------------

@dataclass
class SpecProblem:
    """Everything the specifications of one experiment need.

    t (N,) s; varsigma (N, n) the test signal ς; J_task (N, d, n): the rows
    ``rows`` of J_x = J_p⁻¹ at the desired configurations; translation (m) the commanded
    platform translation; t_f (s) end of the motion; settle_after T (s) and
    band (m) of ST; robustness bound 1/M*; ``discrete``: the problem of the
    1 kHz loop (module docstring; ``residual`` r_k (N, n), ``alpha`` the
    estimator's pole, ``varsigma`` from the held feed-forward); ``cases``:
    {name: ς (N, n)} further test signals for the specifications named in
    ``robust`` (their value is the worst over the nominal signal and the cases);
    ``encoder``: the reading error whose share :mod:`.noise` adds to PPA and
    ST on the 1 kHz loop (None: left out); ``rows``: the task coordinates
    of J_task (the positional ones; x, y on the P-R-R).
    """
    t: np.ndarray
    varsigma: np.ndarray
    J_task: np.ndarray
    translation: float
    t_f: float
    settle_after: float
    band: float
    r_bound: float
    ppa_bound: float
    mismatch: MismatchBound | None = None
    extra: dict = field(default_factory=dict)
    discrete: bool = False
    residual: np.ndarray | None = None
    alpha: float | None = None
    cases: dict = field(default_factory=dict)
    robust: tuple = ("PPA", "ST")
    encoder: EncoderNoise | None = None
    rows: tuple = (0, 1)

    @property
    def bounds(self) -> dict:
        return {"PPA": self.ppa_bound, "ST": self.band, "R": self.r_bound}

    @property
    def dt(self) -> float:
        return float(self.t[1] - self.t[0])

    def plant(self, n: int) -> StateSpace | None:
        """The augmented plant the loops are formed on (None: the continuous (6.62))."""
        return discrete_plant(n, self.dt, self.alpha) if self.discrete else None

    def _check(self, cl):
        if isinstance(cl, DiscreteStateSpace) != self.discrete:
            raise InputValueError("closed loop and specification problem are of different time "
                                  "domains (continuous vs 1 kHz discrete)")

    def task_error(self, cl: StateSpace, n: int, varsigma=None) -> np.ndarray:
        """Δx_xy(t_k) (N, 2) of closed loop ``cl`` (linearized task map) for
        the test signal ``varsigma`` (default the nominal one)."""
        self._check(cl)
        vs = self.varsigma if varsigma is None else varsigma
        u = np.hstack([self.residual, vs]) if self.discrete else vs
        e = error_map(cl, n).simulate(self.t, u)
        return np.einsum("kij,kj->ki", self.J_task, e)

    @property
    def signal_names(self) -> tuple:
        """The test signals: "nominal", then the ``cases``."""
        return ("nominal",) + tuple(self.cases)

    def case_errors(self, cl: StateSpace, n: int) -> np.ndarray:
        """Δx_xy (C, N, 2) of closed loop ``cl`` for every test signal of
        :attr:`signal_names` (nominal first). Linear in the closed loop:
        the errors of Σλᵢ H̄ᵢ are Σλᵢ of the samples' (the multi-model LP,
        :mod:`.multimodel`)."""
        return np.array([self.task_error(cl, n, None if c == "nominal" else self.cases[c])
                         for c in self.signal_names])

    def noise_gram(self, loops, n: int):
        """The encoder's (κs)²Γ^{jl} (m, m, N, 2, 2) of discrete closed loops
        ``loops`` (:func:`.noise.cross_gram`); None without an encoder."""
        if self.encoder is None or not self.discrete or self.encoder.scale == 0:
            return None
        return cross_gram(impulse_responses(loops, self.t, n), self.J_task, self.encoder.scale)

    def pointwise_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """(b (C, N) m, spec (C, N) str): the bound on ‖Δx_xy(t_k)‖ of each
        test signal at each sample that PPA and ST impose (PPA's
        translation·bound/100 throughout, ST's band from t_f + T on; inf
        where neither applies: a case's PPA or ST not in ``robust``) and the
        specification that sets it."""
        after = self.t >= self.t_f + self.settle_after - 1e-12
        C, N = len(self.signal_names), self.t.size
        b_ppa = self.ppa_bound * self.translation / 100.0
        b = np.full((C, N), np.inf)
        spec = np.full((C, N), "PPA", dtype=object)
        for c, name in enumerate(self.signal_names):
            if name == "nominal" or "PPA" in self.robust:
                b[c] = b_ppa
            if name == "nominal" or "ST" in self.robust:
                st = after & (self.band < b[c])
                b[c, st] = self.band
                spec[c, st] = "ST"
        return b, spec

    def evaluate(self, cl: StateSpace, n: int, errors=None) -> dict:
        """{"PPA", "ST", "R"} values (PPA, ST: worst over the nominal signal
        and the ``cases``, with the encoder's share κs√λ_max(Γ_k) of
        :mod:`.noise` if the problem has one) plus display quantities
        (``max_task_error_m``: the nominal signal's, without the encoder;
        ``encoder_share_m``: the largest share); ``errors``: the loop's
        :meth:`case_errors`, if already computed."""
        after = self.t >= self.t_f + self.settle_after - 1e-12
        worst = {"PPA": (-1.0, None), "ST": (-1.0, None)}
        errs = self.case_errors(cl, n) if errors is None else errors
        G = self.noise_gram([cl], n)
        phi = noise_worst(errs, None if G is None else G[0, 0])[0]     # (C, N)
        share = phi[0] - np.linalg.norm(errs[0], axis=1)
        err_nom = phi[0]
        for name, err in zip(self.signal_names, phi, strict=True):
            vals = {"PPA": 100.0 * float(err.max()) / self.translation,
                    "ST": float(err[after].max()) if after.any() else 0.0}
            for k in vals:
                if name == "nominal" or k in self.robust:
                    worst[k] = max(worst[k], (vals[k], name), key=lambda x: x[0])
        h = hinf_norm(T_star(cl, n))
        return {"PPA": worst["PPA"][0], "ST": worst["ST"][0], "R": h.value,
                "PPA_case": worst["PPA"][1], "ST_case": worst["ST"][1],
                "settling_time_s": settling_time(self.t, err_nom, self.band, self.t_f),
                "R_dB": h.db, "R_frequency_rad_s": h.frequency,
                "max_task_error_m": float(np.linalg.norm(errs[0], axis=1).max()),
                "encoder_share_m": float(share.max())}


def sampled_data_values(problem: SpecProblem, Kd, alpha: float,
                        encoder: EncoderNoise | None = None) -> dict:
    """PPA and ST (and the settling time) of the discrete controller ``Kd``
    (input (e_k, ê_k), output v_k, as :class:`~.controller.CSController`
    runs it) on the 1 kHz loop of :mod:`.sampled` with estimator pole
    ``alpha``, driven by the nominal test signal, without the encoder;
    ``encoder_sd_m``: the ``encoder``'s standard deviation s√λ_max(Γ_k) of
    the task error, largest over k (:mod:`.noise`; its ``kappa`` is not
    used). Needs the reference samples of :func:`problem_for`
    (``problem.extra``: ``q``, ``dq``, ``ddq_hold``)."""
    ex = problem.extra
    if not {"q", "dq", "ddq_hold"} <= set(ex):
        raise InputValueError("sampled_data_values needs the reference in problem.extra "
                              "(build the problem with problem_for)")
    n = ex["q"].shape[1]
    cl = lft(discrete_plant(n, problem.dt, alpha), Kd, n_y=2 * n, n_u=n)
    vs = problem.extra.get("varsigma_hold", problem.varsigma)
    u = np.hstack([reference_residual(ex["q"], ex["dq"], problem.dt), vs])
    e = error_map(cl, n).simulate(problem.t, u)
    err = np.linalg.norm(np.einsum("kij,kj->ki", problem.J_task, e), axis=1)
    after = problem.t >= problem.t_f + problem.settle_after - 1e-12
    out = {"PPA": 100.0 * float(err.max()) / problem.translation,
           "ST": float(err[after].max()) if after.any() else 0.0,
           "settling_time_s": settling_time(problem.t, err, problem.band, problem.t_f),
           "max_task_error_m": float(err.max())}
    if encoder is not None:
        G = cross_gram(impulse_responses([cl], problem.t, n), problem.J_task, encoder.std)
        out["encoder_sd_m"] = float(np.sqrt(np.linalg.eigvalsh(G[0, 0])[:, -1].max()))
    return out


def settling_time(t, err, band, t_f) -> float:
    """Time after t_f from which ‖Δx‖ stays ≤ band (s; quasi-convex, for
    display); inf if it never settles within the horizon."""
    out = np.nonzero(err > band)[0]
    if out.size == 0:
        return 0.0
    last = out[-1]
    if last == len(t) - 1:
        return float("inf")
    return max(0.0, float(t[last + 1] - t_f))


def problem_for(setup, *, settle_after: float = 0.05, band: float = 5e-6, ppa_bound: float = 0.25,
                box=None, r_bound: float | None = None,
                discrete: bool = False, alpha: float | None = None,
                cases: dict | None = None, robust=("PPA", "ST"),
                encoder: EncoderNoise | None = None, inputs=None) -> SpecProblem:
    """The :class:`SpecProblem` of an experiment setup (``mech``,
    ``reference``, ``plant``, ``dt``): ς from the setup's plant against the
    default controller model, J_x along the reference, M* over ``box``.
    ``discrete``: the problem of the 1 kHz loop with estimator pole ``alpha``
    (module docstring); ``cases``: {name: plant} of further plants
    whose ς are robust test signals of the specifications in ``robust``;
    ``encoder``: the reading error of the 1 kHz loop (:mod:`.noise`);
    ``inputs``: the :class:`~.inputs.CSDesignInputs` (the translation of
    PPA, the task rows, the box and the workspace sample of M*; without
    them: the x, y rows, the reference's end-to-end translation, ``box``
    over :func:`workspace_poses`)."""
    ref = setup.reference
    mech = setup.mech
    if discrete and not (alpha is not None and 0 <= alpha < 1):
        raise InputValueError(f"a discrete problem needs the estimator pole alpha in [0, 1), got {alpha!r}")
    hold = ref.ddq_hold
    ff = hold if discrete else None
    names = list(cases or {})
    todo = [(setup.plant, ff)] + ([] if discrete else [(setup.plant, hold)]) \
        + [(cases[k], ff) for k in names]
    signals = perturbation_signals(mech, ref, todo)
    vs = signals[0]
    vs_hold = vs if discrete else signals[1]
    extra_cases = dict(zip(names, signals[1 if discrete else 2:], strict=True))
    rows = (0, 1) if inputs is None else tuple(inputs.rows)
    J = np.linalg.inv(ref.Jp)[:, list(rows), :]
    moving = np.nonzero(np.abs(ref.dx).max(axis=1) > 0)[0]
    t_f = float(ref.t[moving[-1] + 1]) if moving.size and moving[-1] + 1 < len(ref) else float(ref.t[-1])
    if inputs is None:
        trans = float(np.linalg.norm(ref.x[-1, :2] - ref.x[0, :2]))
    else:
        trans = float(inputs.translation)
        box = inputs.box
    if trans <= 0:
        raise InputValueError("the experiment does not translate the platform: PPA is undefined")
    mb = None
    if r_bound is None:
        if inputs is None:
            mb = mismatch_bound(mech, box)
        else:
            mb = mismatch_bound(mech, box, poses=inputs.poses, configurations=inputs.configurations)
        r_bound = mb.bound
    extra = {"q": ref.q.copy(), "dq": ref.dq.copy(), "ddq": ref.ddq.copy(),
             "ddq_hold": hold.copy(), "varsigma_hold": vs_hold}
    return SpecProblem(ref.t.copy(), vs, J, trans, t_f, settle_after, band, float(r_bound),
                       ppa_bound, mb, extra=extra, discrete=bool(discrete),
                       residual=reference_residual(ref.q, ref.dq, setup.dt) if discrete else None,
                       alpha=float(alpha) if discrete else None, cases=extra_cases,
                       robust=tuple(robust), encoder=encoder if discrete else None, rows=rows)
