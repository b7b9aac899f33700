"""``prr-dyn export MODEL --controller NAME --out DIR [--experiment EXP]
[--set NAME=VALUE ...] [--samples N] [--check]``: a deployable controller
recorded on a run.

The run is the one ``prr-dyn run EXP --controller NAME [--set ...]`` makes
(:func:`prr_dyn.simulation.runner.run_setup` and
:func:`~prr_dyn.simulation.runner.prepare`, the same functions): the
experiment's reference and plant (profile ``ideal``), its
``controllers:`` entry for NAME, the ``--set`` values over it, the default
sensors, the compiled law in the loop (:mod:`prr_dyn.simulation.loop`).
EXP is a preset, a shipped experiment file's name or the path of an
experiment file; without it the P-R-R runs ``ch5-line`` and any other
mechanism holds its neutral pose for :data:`HOLD_DURATION` s.
:func:`record` takes, per sample, the encoder reading, the reference row
and the force the law commanded, and the law's parameters and state after
``reset`` at the first reading; :func:`prr_dyn.control.deploy.write_controller`
writes the C of the law with that run as the harness's replay, and
``--check`` compiles the harness and replays the run through the C
(:func:`prr_dyn.control.deploy.build_and_check`): exit status 1 if a
sample's force differs from the compiled law's by more than
:data:`prr_dyn.control.deploy.TOLERANCE` relative.

This module sits above the simulation layer (it runs the simulator); the C
generation below it, in the control layer, takes the recorded run as data.
"""
from __future__ import annotations

import argparse
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from prr_dyn.control import deploy, registry
from prr_dyn.errors import InputValueError
from prr_dyn.simulation import experiment as experiments
from prr_dyn.simulation import runner

if TYPE_CHECKING:
    from prr_dyn.model.mechanism import Mechanism

__all__ = ["Recording", "record", "export_controller", "extend_export_parser", "HOLD_DURATION",
           "DEFAULT_EXPERIMENTS"]

#: s: the length of the neutral-pose hold recorded without ``--experiment``
#: (201 samples at 1 kHz, as long as the P-R-R's ``ch5-line``).
HOLD_DURATION = 0.2

#: The experiment recorded without ``--experiment``, per built-in model name.
DEFAULT_EXPERIMENTS = {"prr": "ch5-line"}


@dataclass
class Recording:
    """A recorded run of a controller's compiled law.

    ``law``: the :class:`~prr_dyn.control.laws.common.Law`; ``params`` its
    parameters (SI); ``x0`` its state after ``reset`` at the first reading;
    ``q_guess`` (nv; m | rad) the closure warm start of that reset (the
    reference's first closed configuration); ``records`` per sample
    (reading y, reference row r, commanded force τ in N | N·m); ``setup``
    the run's :class:`~prr_dyn.simulation.experiment.Setup`; ``options``
    the controller options it was made with; ``controller`` the controller
    object, left reset at the first reading; ``mech`` the mechanism."""
    law: Any
    params: np.ndarray
    x0: np.ndarray
    q_guess: np.ndarray
    records: list
    setup: experiments.Setup
    options: dict
    controller: Any

    @property
    def mech(self) -> Any:
        return self.setup.mech

    @property
    def description(self) -> str:
        """What was recorded, one phrase."""
        exp = self.setup.experiment
        what = f"experiment {exp.name}" if exp.source != "hold" else "holding the neutral pose"
        opts = ", ".join(f"{k}={v}" for k, v in self.options.items())
        source = getattr(self.controller, "gain_source", None)
        return (f"the compiled law in the closed loop, {what}" + (f", options {opts}" if opts else "")
                + (f" (gains: {source})" if source else ""))


def _model_files(model: str | Path | None, yaml: str | Path | None) -> tuple[Path, Path | None]:
    """(URDF, side file or None), resolved: a built-in name and its file are the same model."""
    from prr_dyn.model.mechanism import BUILTIN, builtin_path
    model = "prr" if model is None else model
    if isinstance(model, str) and model in BUILTIN and not Path(model).is_file():
        urdf, side = BUILTIN[model]
        return (builtin_path(urdf).resolve(),
                (Path(yaml).resolve() if yaml else builtin_path(side).resolve() if side else None))
    return Path(model).resolve(), Path(yaml).resolve() if yaml else None


def _check_model(model: str | Path, yaml: str | Path | None, exp: experiments.Experiment) -> None:
    """:class:`InputValueError` if MODEL (and ``--yaml``) are not the model the experiment runs on."""
    if _model_files(model, yaml) != _model_files(exp.model, exp.yaml):
        side = f" with {exp.yaml}" if exp.yaml else ""
        raise InputValueError(f"experiment {exp.name!r} runs on model {str(exp.model)!r}{side}, not on "
                              f"{str(model)!r}{' with ' + str(yaml) if yaml else ''}: export the model "
                              "the experiment names")


def hold_experiment(mech: Mechanism, duration: float = HOLD_DURATION) -> experiments.Experiment:
    """An experiment that holds ``mech`` at its neutral pose for ``duration`` s
    (two equal vertices; no payload, the controllers' default options)."""
    from prr_dyn.model.kinematics import task_pose
    pose = np.asarray(task_pose(mech.state(mech.neutral[mech.idx_qa])), float)
    return experiments.Experiment(
        name="hold", title=f"{mech.name} holding its neutral pose", section="",
        vertices=np.vstack([pose, pose]), v_max=1.0, a_max=1.0, duration=duration,
        model=mech.name, source="hold")


def record(model: str | Path, controller: str, *,
           experiment: str | Path | experiments.Experiment | None = None,
           set_options: list[str] | None = None, samples: int | None = None, yaml: str | Path | None = None,
           allow_outside_limits: bool = False) -> Recording:
    """Record the run of ``controller``'s compiled law (module docstring).

    Parameters
    ----------
    model : str or Path
        A built-in name or a URDF path: the model the experiment runs on.
    controller : str
        A registry name with a compiled law (pid, ct, sync, as, adaptive, cs).
    experiment : str or Path or Experiment, optional
        A preset, a shipped experiment file's name or an experiment file;
        default :data:`DEFAULT_EXPERIMENTS`, else a hold of the neutral pose.
    set_options : list of str, optional
        ``NAME=VALUE`` controller options over the experiment's (``--set``, SI).
    samples : int, optional
        Record the first ``samples`` (≥ 2) samples of the run only (the head
        of the reference: the same samples as the whole run's first ones).
    yaml : str or Path, optional
        Extended-URDF YAML side file of ``model``.
    allow_outside_limits : bool, optional
        For the hold only: accept an assembly outside the joint limits (an
        experiment's own key decides for an experiment).

    Returns
    -------
    Recording

    Raises
    ------
    InputValueError
        An unknown controller or experiment, an experiment for another
        model, a bad ``--set`` pair or option, ``samples`` < 2, or a
        controller without a compiled law.
    ExperimentFileError
        A malformed experiment file.
    ClosureError
        The loop does not close during the run.
    """
    from prr_dyn.control.laws import law_for, reference_rows, unsupported
    registry.factory(controller)              # typed errors before the load and the run
    if samples is not None and (isinstance(samples, bool) or samples < 2):
        raise InputValueError(f"--samples must be at least 2, got {samples}")
    mech = None
    if experiment is None and isinstance(model, str) and model in DEFAULT_EXPERIMENTS and yaml is None:
        experiment = DEFAULT_EXPERIMENTS[model]
    if experiment is None:
        from prr_dyn.model.mechanism import load
        mech = load(model, yaml, allow_outside_limits=allow_outside_limits)
        experiment = hold_experiment(mech)
    else:
        exp = experiments.resolve(experiment)
        _check_model(model, yaml, exp)
        if allow_outside_limits and not exp.allow_outside_limits:
            raise InputValueError(f"--allow-outside-limits: with an experiment its key "
                                  f"allow_outside_limits decides (as for prr-dyn run); {exp.name!r} "
                                  "does not set it")
        experiment = exp
    st, options = runner.run_setup(experiment, controller, set_options=set_options, mech=mech)
    # the controller of the whole run (its context holds the whole reference), run on its head
    sim, ctrl = runner.prepare(st, controller, controller_options=options)
    law = law_for(ctrl)
    if law is None:
        raise InputValueError(f"controller {controller!r} has no compiled law to export: "
                              f"{unsupported(ctrl) or 'the law was not built'}")
    ref = st.reference if samples is None else st.reference.head(samples)
    res = sim.run(ctrl, ref, progress=True, compiled=True, label=f"{st.experiment.name} {controller}")
    rows = reference_rows(ref)
    records = [(res.y[k].copy(), rows[k], res.tau_cmd[k].copy()) for k in range(len(res.t))]
    # the state after reset at the first reading, as the loop formed it (reset again:
    # the run left the controller at its final state)
    ctrl.reset(res.t[0], res.y[0].copy(), ref.sample(0))
    # the options the controller was built with: the experiment's, under the --set ones
    merged = registry.layered_options(controller, st.experiment, "ideal", options)[0]
    return Recording(law, law.params_of(ctrl), law.state_of(ctrl), ref.q_full[0].copy(),
                     records, st, merged, ctrl)


def export_controller(model: str | Path, controller: str, out_dir: str | Path,
                      **kwargs: Any) -> tuple[Recording, dict[str, Path]]:
    """:func:`record` the run (``kwargs``: its keywords) and write the C
    controller with it as the harness's replay into ``out_dir``
    (:func:`prr_dyn.control.deploy.write_controller`).

    Returns
    -------
    (Recording, dict)
        The recording and kind → path of every file written.
    """
    out = Path(out_dir)
    if out.exists() and not out.is_dir():                   # before the run
        raise InputValueError(f"--out {out}: exists and is not a directory")
    rec = record(model, controller, **kwargs)
    paths = deploy.write_controller(rec.law, rec.mech, controller, out, params=rec.params, x0=rec.x0,
                                    q_guess=rec.q_guess, records=rec.records,
                                    recorded=rec.description)
    return rec, paths


def extend_export_parser(parser: argparse.ArgumentParser) -> None:
    """Add ``--controller NAME [--experiment EXP] [--set NAME=VALUE ...]
    [--samples N] [--check]`` to ``prr-dyn export``: with ``--controller`` it
    writes the deployable controller (:func:`export_controller`) instead of
    the model export."""
    parser.add_argument("--controller", default=None,
                        help="write the C of this controller's sample law and a replay harness")
    parser.add_argument("--experiment", default=None, metavar="EXP",
                        help="experiment (preset, shipped experiment file or YAML path) whose run, "
                             "options and gains the export records, as prr-dyn run EXP would use them "
                             "(default ch5-line for prr, else holding the neutral pose)")
    parser.add_argument("--set", action="append", metavar="NAME=VALUE",
                        help="controller option over the experiment's, as for prr-dyn run "
                             "(e.g. --set bandwidth=100; repeatable)")
    parser.add_argument("--samples", type=int, default=None, help="record the run's first N samples only")
    parser.add_argument("--check", action="store_true",
                        help="compile the harness and replay the run through the C "
                             "(exit 1 if it does not match the compiled law)")
    model_export = parser.get_default("func")

    def run(args: argparse.Namespace) -> int:
        if args.controller is None:
            if args.check or args.experiment or args.samples is not None or args.set:
                raise InputValueError("--check, --experiment, --set and --samples need --controller NAME")
            return model_export(args)
        if args.compile:
            raise InputValueError("--compile builds the model library; with --controller use --check")
        if args.mjcf:
            raise InputValueError("--mjcf writes the model for MuJoCo; it does not combine with --controller")
        if args.out is None:
            raise InputValueError("prr-dyn export --controller needs --out DIR")
        rec, paths = export_controller(args.model, args.controller, args.out, experiment=args.experiment,
                                       set_options=args.set, samples=args.samples, yaml=args.yaml,
                                       allow_outside_limits=args.allow_outside_limits)
        print(f"recorded  {len(rec.records)} samples: {rec.description}")
        for kind, p in paths.items():
            print(f"{kind:9s} {p}")
        if args.check:
            status, text = deploy.build_and_check(args.out)
            print(text.strip())
            return 0 if status == 0 else 1
        return 0
    parser.set_defaults(func=run)
