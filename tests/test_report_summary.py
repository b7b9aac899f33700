"""The first section of the reproduce report (prr_dyn.thesis.reproduce.summary)
on a small synthetic result set: verdict counts, the lab/ideal columns, one
line per failed claim or check with its cause and a working link."""
from __future__ import annotations

import re

from prr_dyn.thesis import reproduce

SECTIONS = {"ch4-line": "Table 4.2: ch4-line (line, §4.3; 0.230 s)",
            "ch5-quad": "Table 5.4: ch5-quad (quadrilateral, §5.4; 1.000 s)",
            "ch6-step": "ch. 6: convex synchronized control (`cs`), ch6-step",
            reproduce.CLAIMS_SECTION: reproduce.CLAIMS_HEADING}
COUNT_MM = 0.0015


def claim(text, verdict, d, context):
    return {"claim": f"{text} (max_joint_error_mm)", "verdict": verdict, "mean_difference": d,
            "ci95": [d - 0.001, d + 0.001], "runs": 30, "metric": "max_joint_error_mm", "context": context}


CLAIMS = [claim("synchronized beats PID", "holds", -0.2, "ch4-line, plant lab"),
          claim("synchronized beats PID", "holds", -0.01, "ch4-line, plant ideal"),
          claim("A-S beats adaptive", "holds", -0.1, "ch5-quad, plant lab"),
          claim("A-S beats adaptive", "fails", 0.0004, "ch5-quad, plant ideal"),     # below a count
          claim("adaptive beats PID", "fails", 0.05, "ch5-quad, plant lab"),
          claim("adaptive beats PID", "not distinguishable", 0.0, "ch5-quad, plant ideal")]
CHECKS = [("ch5-quad", "A-S estimates reach the true masses (≤ 1 %), one run", True, "m 0.1 %"),
          ("ch6-step", "C-S: the combination meets PPA, ST, R", False, "PPA 0.2 %",
           "the combination misses PPA"),
          ("ch4-line", "a check without a stated cause", False, "3.2 vs 1.0 mm")]


def lead(**kw):
    # lab simulated errors equal the thesis's, ideal ones a twentieth
    cells = [("lab", v, v) for v in (0.2, 0.5, 0.7)] + [("ideal", v / 20, v) for v in (0.2, 0.5, 0.7)]
    return reproduce.summary(CLAIMS, CHECKS, SECTIONS, reproduce.thesis_ratios(cells), 30, COUNT_MM, **kw)


def test_anchor_is_githubs():
    assert reproduce.anchor(SECTIONS["ch4-line"]) == "#table-42-ch4-line-line-43-0230-s"
    assert reproduce.anchor("ch. 6: convex synchronized control (`cs`), ch6-step") == \
        "#ch-6-convex-synchronized-control-cs-ch6-step"


def test_summary_counts_and_columns():
    md = lead()
    text = "\n".join(md)
    assert md[0] == "## Summary"
    assert "6 judged, 3 holds, 2 fails, 1 not distinguishable" in text
    assert "`ideal` 1 holds, 1 fails, 1 not distinguishable; `lab` 2 holds, 1 fails, 0 not distinguishable" \
        in text
    assert "1 of 3 hold" in text
    assert "`lab` errors are 1× the thesis's and `ideal` errors 0.05×" in text
    assert "`ideal` errors are 20× smaller" in text
    assert "Quick run" not in text and "Quick run" in "\n".join(lead(quick=True))


def test_each_failure_one_line_with_cause_and_link():
    md = lead()
    fails = [x for x in md if x.startswith("- **fails**")]
    nos = [x for x in md if x.startswith("- **no**")]
    assert len(fails) == 2 and len(nos) == 2
    below, above = fails
    assert "A-S beats adaptive" in below and "below one encoder count" in below and "not the comparison" in below
    assert "adaptive beats PID" in above and "smaller by 0.0500 mm" in above and "not the comparison" not in above
    assert "the combination misses PPA" in nos[0] and "measured: 3.2 vs 1.0 mm" in nos[1]
    targets = {reproduce.anchor(h) for h in SECTIONS.values()}
    for line in fails + nos:
        links = re.findall(r"\]\((#[^)]+)\)", line)
        assert len(links) == 1 and links[0] in targets, line


def test_no_failures_no_failure_list():
    ok = [c for c in CLAIMS if c["verdict"] != "fails"]
    md = reproduce.summary(ok, CHECKS[:1], SECTIONS, {"ideal": 1.0}, 30, COUNT_MM)
    assert not any(x.startswith("- **") for x in md) and "What fails" not in "\n".join(md)
