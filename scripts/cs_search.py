"""Re-run the rule that picks the discrete C-S design's sample controllers
(control/convex/search.py) on the full 1 kHz grid of ch6-step.

    python scripts/cs_search.py [--max-seconds 480]

Prints the chosen (name, ω rad/s, ζ), the LP's smallest relative slack and
λ; compare with control/convex/design.py's DISCRETE_SAMPLES.
"""
import argparse
import time

from prr_dyn.control.convex import design, search
from prr_dyn.thesis import experiments


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--max-seconds", type=float, default=480.0,
                    help="wall time for solving triples (s); 0: no limit")
    a = ap.parse_args()
    st = experiments.setup("ch6-step")
    d = design.design(st)
    t0 = time.perf_counter()
    r = search.search_samples(d.problem, d.coupling, max_seconds=a.max_seconds or None)
    print(f"samples {r.samples}, slack {r.slack:.4g}, lambda {r.lam.round(4).tolist()} "
          f"({time.perf_counter() - t0:.0f} s); design.DISCRETE_SAMPLES = {design.DISCRETE_SAMPLES}")


if __name__ == "__main__":
    main()
