"""C-S on the laboratory plant with and without the declared friction fed
forward, and the ablations (:mod:`prr_dyn.thesis.ch6_lab`).

    python scripts/cs_lab.py [--variations 4] [--seeds 3] [--kappa 0] [--json]

``--kappa``: the design's multiple of the encoder's deviation in PPA and ST
(control/convex/noise.py; default the design's, 0).
"""
from __future__ import annotations

import argparse
import json

from prr_dyn.thesis import ch6_lab


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--variations", type=int, default=4, help="lab plant variations 0..N-1")
    ap.add_argument("--seeds", type=int, default=3, help="encoder noise seeds 0..N-1")
    ap.add_argument("--kappa", type=float, default=None,
                    help="design with the encoder's share at this multiple of its deviation")
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args(argv)
    opts = None if a.kappa is None else {"kappa": a.kappa}
    rep = ch6_lab.study(variations=range(a.variations), seeds=range(a.seeds), design_options=opts)
    print(json.dumps(rep, indent=2) if a.json else ch6_lab.markdown(rep))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
