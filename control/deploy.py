"""A deployable controller: self-contained C of one compiled sample law.

``prr-dyn export MODEL --controller NAME --out DIR`` writes

* ``<p>_law_step.c``, ``<p>_law_init.c`` with their headers and the
  umbrella header ``<p>_law.h``: CasADi's generated C of the law and of its
  initial state (:func:`prr_dyn.symbolic.codegen.generate_sources`, the
  model export's generator; no CasADi runtime, only ``math.h``; CasADi's
  calling convention);
* ``<p>_controller.h``, ``<p>_controller.c``: one call per sample,
  ``<p>_controller_step(x, y, r, p, tau, x_next, log)``, on static work
  arrays of the sizes the generator states (no heap allocation); the
  header documents the layouts of x (state), r (reference sample),
  p (parameters) and log, entry by entry, with units;
* ``params.csv``, ``x0.csv``, ``q_guess.csv``: the parameters of the exported
  controller, its state after ``reset`` on the recorded run's first reading
  (the Python reference's) and the closure warm start of that reset;
* ``run.csv``: a recorded run of the Python reference (the closed loop of
  the simulator with default plant and sensors): per sample the reading y,
  the reference row r and the force τ it commanded, 17 significant digits;
* ``harness.c``: reads the CSV files, forms the initial state with
  ``<p>_controller_init`` from the first reading (checked entry by entry
  against x0.csv, 1e-12 relative), replays the run through the step
  function and reports the largest per-sample relative difference
  max_i |τ_C − τ_py| / max(max_i |τ_py|, 1e-300) (exit status 0 iff
  ≤ 1e-12); ``Makefile`` and README.md.

SI units throughout (the layouts in the header say which).
"""
from __future__ import annotations

import os
import re
import subprocess
from pathlib import Path

import numpy as np

from prr_dyn.errors import InputValueError, PrrDynError

__all__ = ["write_controller", "build_and_check", "c_prefix", "TOLERANCE"]

#: The harness's per-sample bound on the relative force difference: C and
#: the Python reference differ by the order of floating-point operations
#: only (generated C against numpy/LAPACK), ≤ 3e-14 measured.
TOLERANCE = 1e-12


def _csv(path: Path, header, rows) -> None:
    with open(path, "w") as fh:
        fh.write(",".join(header) + "\n")
        for row in rows:
            fh.write(",".join(f"{v:.17g}" for v in row) + "\n")


def _names(layout) -> list:
    out = []
    for b in layout.blocks:
        out += [b.name] if b.size == 1 else [f"{b.name}[{i}]" for i in range(b.size)]
    return out


def _header(prefix, name, law, mech, sizes) -> str:
    n = mech.n
    doc = "\n".join([
        f"/* {prefix}_controller.h: the '{name}' controller of {mech.name}, one sample per call.",
        " *",
        f" * int {prefix}_controller_step(const double *x, const double *y, const double *r,",
        " *                             const double *p, double *tau, double *x_next, double *log);",
        " *",
        f" * int {prefix}_controller_init(const double *y0, const double *r0, const double *p,",
        " *                             const double *q_guess, double *x0);",
        " *",
        " * init: the state after reset at the first reading y0 and reference sample r0,",
        f" * the closure warm-started from q_guess ({mech.model.nv} entries, m | rad: the",
        " * reference's first closed configuration); returns 1 if a closure solve failed.",
        " * step: at each sample t_k (period p[dt]): y the encoder reading of the actuated joints,",
        " * r the reference sample, x the state of the last call (x0 after reset), p the",
        " * parameters; writes the force tau (the drive clips it at p[force_limit]), the",
        " * next state and the logged signals. Returns 0 on success. No heap allocation:",
        " * static work arrays of the sizes below (not re-entrant: one controller per",
        " * program, or copy the file). log[0] (model_ok) is 1 iff every closure solve",
        " * converged; treat 0 as a fault.",
        " * All vectors dense, matrices column-major, SI units.",
        *([" * " + law.spec.header_note] if getattr(law.spec, "header_note", "") else []),
        " *",
        f" * y: {n} entries (m | rad per actuated joint); tau: {n} entries (N | N m).",
        " *"]
        + [f" * {law.state.name} x ({law.state.size} entries):"]
        + [" *   " + ln for ln in law.state.table().splitlines()] + [" *"]
        + [f" * reference r ({law.ref.size} entries):"]
        + [" *   " + ln for ln in law.ref.table().splitlines()] + [" *"]
        + [f" * parameters p ({law.params.size} entries):"]
        + [" *   " + ln for ln in law.params.table().splitlines()] + [" *"]
        + [f" * log ({law.log.size} entries):"]
        + [" *   " + ln for ln in law.log.table().splitlines()])
    doc = doc.replace("*/", "* /") + "\n */"
    defs = "\n".join(f"#define {prefix.upper()}_{k} {v}" for k, v in sizes.items())
    return f"""{doc}
#ifndef {prefix.upper()}_CONTROLLER_H
#define {prefix.upper()}_CONTROLLER_H
{defs}
int {prefix}_controller_init(const double *y0, const double *r0, const double *p,
                             const double *q_guess, double *x0);
int {prefix}_controller_step(const double *x, const double *y, const double *r, const double *p,
                             double *tau, double *x_next, double *log);
#endif
"""


def _source(prefix, fname, iname) -> str:
    P = prefix.upper()
    return f"""/* {prefix}_controller.c: static work arrays around the generated law. */
#include "{prefix}_law.h"
#include "{prefix}_controller.h"

static casadi_int iw[{P}_SZ_IW > 0 ? {P}_SZ_IW : 1];
static casadi_real w[{P}_SZ_W > 0 ? {P}_SZ_W : 1];

int {prefix}_controller_step(const double *x, const double *y, const double *r, const double *p,
                             double *tau, double *x_next, double *log) {{
    const casadi_real *arg[{P}_SZ_ARG] = {{0}};
    casadi_real *res[{P}_SZ_RES] = {{0}};
    arg[0] = x; arg[1] = y; arg[2] = r; arg[3] = p;
    res[0] = tau; res[1] = x_next; res[2] = log;
    return {fname}(arg, res, iw, w, 0);
}}

int {prefix}_controller_init(const double *y0, const double *r0, const double *p,
                             const double *q_guess, double *x0) {{
    const casadi_real *arg[{P}_SZ_ARG] = {{0}};
    casadi_real *res[{P}_SZ_RES] = {{0}};
    casadi_real ok = 0;
    arg[0] = y0; arg[1] = r0; arg[2] = p; arg[3] = q_guess;
    res[0] = x0; res[1] = &ok;
    if ({iname}(arg, res, iw, w, 0)) return 2;
    return ok == 1.0 ? 0 : 1;
}}
"""


def _harness(prefix, tol) -> str:
    P = prefix.upper()
    return f"""/* harness.c: replay run.csv through {prefix}_controller_step and compare tau. */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include "{prefix}_controller.h"

static int read_row(FILE *f, double *v, int n) {{
    static char line[1 << 16];
    if (!fgets(line, sizeof line, f)) return 0;
    char *s = line;
    for (int i = 0; i < n; ++i) {{
        char *end;
        v[i] = strtod(s, &end);
        if (end == s) return -1;
        s = (*end == ',') ? end + 1 : end;
    }}
    return 1;
}}

static FILE *open_csv(const char *dir, const char *name) {{
    static char path[4096];
    snprintf(path, sizeof path, "%s/%s", dir, name);
    FILE *f = fopen(path, "r");
    if (!f) {{ fprintf(stderr, "cannot open %s\\n", path); exit(2); }}
    char skip[1 << 16];
    if (!fgets(skip, sizeof skip, f)) {{ fprintf(stderr, "%s is empty\\n", path); exit(2); }}
    return f;
}}

int main(int argc, char **argv) {{
    const char *dir = argc > 1 ? argv[1] : ".";
    static double x[{P}_NX], xn[{P}_NX], p[{P}_NP], row[2 * {P}_NU + {P}_NR], tau[{P}_NU], lg[{P}_NLOG];
    FILE *f = open_csv(dir, "params.csv");
    if (read_row(f, p, {P}_NP) != 1) {{ fprintf(stderr, "bad params.csv\\n"); return 2; }}
    fclose(f);
    static double x0_py[{P}_NX], qg[{P}_NQ];
    f = open_csv(dir, "x0.csv");
    if (read_row(f, x0_py, {P}_NX) != 1) {{ fprintf(stderr, "bad x0.csv\\n"); return 2; }}
    fclose(f);
    f = open_csv(dir, "q_guess.csv");
    if (read_row(f, qg, {P}_NQ) != 1) {{ fprintf(stderr, "bad q_guess.csv\\n"); return 2; }}
    fclose(f);
    f = open_csv(dir, "run.csv");
    double worst = 0.0, init_worst = 0.0;
    long k = 0, worst_k = 0, faults = 0;
    int got;
    while ((got = read_row(f, row, 2 * {P}_NU + {P}_NR)) == 1) {{
        const double *y = row, *r = row + {P}_NU, *tau_py = row + {P}_NU + {P}_NR;
        if (k == 0) {{      /* the state after reset, from the first reading: against x0.csv */
            if ({prefix}_controller_init(y, r, p, qg, x) != 0) ++faults;
            for (int i = 0; i < {P}_NX; ++i) {{
                double s = fabs(x0_py[i]) > 1e-300 ? fabs(x0_py[i]) : 1e-300;
                double e = fabs(x[i] - x0_py[i]) / s;
                if (!(e <= init_worst)) init_worst = e;
            }}
        }}
        if ({prefix}_controller_step(x, y, r, p, tau, xn, lg) != 0) {{ fprintf(stderr, "step failed\\n"); return 2; }}
        if (lg[0] != 1.0) ++faults;
        double scale = 1e-300, diff = 0.0;
        for (int i = 0; i < {P}_NU; ++i) {{
            if (fabs(tau_py[i]) > scale) scale = fabs(tau_py[i]);
            double d = fabs(tau[i] - tau_py[i]);
            if (!(d <= diff)) diff = d;          /* NaN counts as the worst */
        }}
        double rel = diff / scale;
        if (!(rel <= worst)) {{ worst = rel; worst_k = k; }}
        memcpy(x, xn, sizeof x);
        ++k;
    }}
    fclose(f);
    if (got < 0 || k == 0) {{ fprintf(stderr, "bad run.csv at row %ld\\n", k); return 2; }}
    printf("samples %ld\\ninit_max_relative_error %.3e\\nmax_relative_error %.3e\\nworst_sample %ld\\n"
           "model_faults %ld\\n", k, init_worst, worst, worst_k, faults);
    return (worst <= {tol!r} && init_worst <= {tol!r} && faults == 0) ? 0 : 1;
}}
"""


def c_prefix(mech, controller: str) -> str:
    """The prefix of the exported C names: ``<model>_<controller>`` (e.g. ``prr_as``)."""
    from prr_dyn.symbolic import codegen
    return f"{codegen.c_prefix(mech)}_{re.sub(r'[^0-9A-Za-z_]', '_', controller)}"


def write_controller(law, mech, controller: str, out_dir, *, params, x0, q_guess, records,
                     recorded: str = "", tolerance: float = TOLERANCE) -> dict:
    """Write the deployable controller of ``law`` and its replay harness
    (module docstring) into ``out_dir``.

    Parameters
    ----------
    law : Law
        The compiled sample law (:func:`prr_dyn.control.laws.law_for`).
    mech : Mechanism
        The mechanism the law controls.
    controller : str
        The controller's registry name (in the C names and the header).
    out_dir : str or Path
        Output directory (created).
    params : array_like, shape (law.params.size,)
        The law's parameters (SI units, the header's layout p).
    x0 : array_like, shape (law.state.size,)
        The state after ``reset`` at the first reading of ``records``.
    q_guess : array_like, shape (nv,)
        Warm start of the reset's closure solve (m | rad).
    records : sequence of (y, r, tau)
        Per sample the reading (m | rad), the reference row (the header's
        layout r) and the force the law commanded (N | N·m).
    recorded : str, optional
        What the records are (one phrase, for the README).
    tolerance : float, optional
        The harness's bound on the per-sample relative force difference
        (and on the relative error of the initial state).

    Returns
    -------
    dict
        kind → path of every file written.

    Raises
    ------
    InputValueError
        ``out_dir`` exists and is not a directory.
    PrrDynError
        A file cannot be written.
    """
    from prr_dyn.symbolic import codegen
    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise InputValueError(f"--out {out}: exists and is not a directory")
    prefix = c_prefix(mech, controller)
    fname = f"{prefix}_law"
    iname = f"{prefix}_init"
    fns = {"step": codegen.renamed(law.function, fname), "init": codegen.renamed(law.init, iname)}
    sizes = {k: max(getattr(f, k.lower())() for f in fns.values())
             for k in ("SZ_ARG", "SZ_RES", "SZ_IW", "SZ_W")}
    sizes.update(NX=law.state.size, NU=mech.n, NR=law.ref.size, NP=law.params.size,
                 NLOG=law.log.size, NQ=mech.model.nv)
    try:
        out.mkdir(parents=True, exist_ok=True)
        sources, h_path = codegen.generate_sources(fns, out, f"{prefix}_law")
        paths = {"law_c": sources["step"], "init_c": sources["init"], "law_h": h_path}
        paths["h"] = out / f"{prefix}_controller.h"
        paths["h"].write_text(_header(prefix, controller, law, mech, sizes))
        paths["c"] = out / f"{prefix}_controller.c"
        paths["c"].write_text(_source(prefix, fname, iname))
        paths["harness"] = out / "harness.c"
        paths["harness"].write_text(_harness(prefix, tolerance))
        _csv(out / "params.csv", _names(law.params), [params])
        _csv(out / "x0.csv", _names(law.state), [x0])
        _csv(out / "q_guess.csv", [f"q_guess[{i}]" for i in range(len(q_guess))], [q_guess])
        ref_names = [f"r_{c}" for c in _names(law.ref)]
        _csv(out / "run.csv", [f"y[{i}]" for i in range(mech.n)] + ref_names
             + [f"tau[{i}]" for i in range(mech.n)],
             [np.concatenate([y, r, tau]) for y, r, tau in records])
        paths.update(params=out / "params.csv", x0=out / "x0.csv", q_guess=out / "q_guess.csv",
                     run=out / "run.csv")
        srcs = " ".join(["harness.c", f"{prefix}_controller.c", *(p.name for p in sources.values())])
        paths["makefile"] = out / "Makefile"
        paths["makefile"].write_text(f"CC ?= cc\nCFLAGS ?= -O2\n\nharness: {srcs}\n\t$(CC) $(CFLAGS) "
                                     f"-o $@ {srcs} -lm\n\ncheck: harness\n\t./harness .\n")
        paths["readme"] = out / "README.md"
        paths["readme"].write_text(
            f"# `{controller}` controller of `{mech.name}` as C\n\n"
            f"`{prefix}_controller.h` documents the call and the layouts (state, reference, "
            f"parameters, log) with units. `make check` builds `harness` and replays `run.csv` "
            f"({len(records)} samples{': ' + recorded if recorded else ''}): "
            f"it prints the largest per-sample relative force difference and exits 0 iff it is "
            f"<= {tolerance:g}.\n")
    except OSError as exc:
        raise PrrDynError(f"cannot write the controller export into {out}: {exc.strerror or exc}") from None
    return paths


def build_and_check(out_dir) -> tuple[int, str]:
    """Compile the harness with the system compiler and run it: (exit status, stdout)."""
    from prr_dyn.symbolic.build import find_compiler
    cc = find_compiler()
    if cc is None:
        raise PrrDynError("no C compiler found (set $CC)")
    out = Path(out_dir)
    srcs = [str(p) for p in sorted(out.glob("*.c"))]
    exe = out / "harness"
    r = subprocess.run([cc[0], "-O1", "-o", str(exe), *srcs, "-lm"], capture_output=True, text=True,
                       timeout=600)
    if r.returncode != 0:
        raise PrrDynError(f"{cc[0]} failed: {r.stderr.strip()[:2000]}")
    r = subprocess.run([str(exe), str(out)], capture_output=True, text=True, timeout=600,
                       env=dict(os.environ))
    return r.returncode, r.stdout + r.stderr
