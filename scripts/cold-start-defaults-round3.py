#!/usr/bin/env python3
"""Round 3 of the cold start's defaults study: its rule applied (docs/cold-start.md,
"Defaults by evidence", Round 3).

    python3 scripts/cold-start-defaults-round3.py

reads the merged sweeps' rows.csv under results/sweeps/: the default's grid runs (round 1,
`cold-start-defaults`, method catoa), the candidate's (`cold-start-defaults-round3`), and the
three hall cells (`cold-start-defaults-hall`, `-twr`, `-twr-ss`, each with both fits, told
apart by `experiment.cold_start.estimate_link_sigma`). It writes
results/sweeps/cold-start-defaults-round3/verdict.md: per cell each fit's mean ranging and
localization RMSE against catoa-eq9's and raw's, its mean ratio to the oracle (m_V), failed
runs, the rule's checks and its verdict. Standard library only; it reports what the sweeps
computed.
"""

import csv
import math
from collections import OrderedDict
from pathlib import Path

SWEEPS = Path("results/sweeps")
GRID_KEYS = ["nodes.placement.kind", "nodes.count", "radio.channel.nlos_probability"]
ESTIMATE_KEY = "experiment.cold_start.estimate_link_sigma"
HALL = [("hall cold start", "cold-start-defaults-hall"),
        ("hall DS-TWR network", "cold-start-defaults-twr"),
        ("hall SS-TWR network", "cold-start-defaults-twr-ss")]  # fmt: skip
FITS = ["fixed 3 cm (the default)", "estimated"]
ELIGIBLE_FACTOR = 1.05  # rule 1
TIE = 0.01  # rule 2


def number(text):
    """A CSV cell as a float, None when empty or not finite."""
    try:
        v = float(text)
    except ValueError:
        return None
    return v if math.isfinite(v) else None


def rows(name):
    with open(SWEEPS / name / "rows.csv", newline="") as f:
        return list(csv.DictReader(f))


def cell_label(row):
    kind, count, nlos = (row[k] for k in GRID_KEYS)
    return f"{kind} {count} {round(100 * float(nlos))} %"


class Cell:
    """One fit's runs in one cell: what catoa, catoa-eq9 and raw scored."""

    def __init__(self):
        self.runs = []

    def add(self, row):
        self.runs.append(row)

    def mean(self, metric, method):
        vals = [number(r.get(f"{metric}.{method}", "")) for r in self.runs]
        vals = [v for v in vals if v is not None]
        return sum(vals) / len(vals) if vals else None

    def failures(self, method):
        return sum(1 for r in self.runs if (number(r.get(f"fit_failures.{method}", "")) or 0) > 0)

    def m_v(self):
        ratios = []
        for r in self.runs:
            c, o = number(r.get("ranging_rmse_m.catoa", "")), number(r.get("ranging_rmse_m.oracle", ""))
            if c is not None and o:
                ratios.append(c / o)
        return sum(ratios) / len(ratios) if ratios else None


def collect():
    """cells[fit][label] -> Cell, in a fixed order."""
    cells = {fit: OrderedDict() for fit in FITS}
    for fit, name in zip(FITS, ["cold-start-defaults", "cold-start-defaults-round3"]):
        for r in rows(name):
            cells[fit].setdefault(cell_label(r), Cell()).add(r)
    for label, name in HALL:
        for r in rows(name):
            fit = FITS[1] if r[ESTIMATE_KEY].strip().lower() == "true" else FITS[0]
            cells[fit].setdefault(label, Cell()).add(r)
    return cells


def checks(cell):
    """The rule 1 checks one cell fails, as text."""
    out = []
    for metric, what in [("ranging_rmse_m", "ranging"), ("localization_rmse_m", "localization")]:
        c, e = cell.mean(metric, "catoa"), cell.mean(metric, "catoa-eq9")
        if c is not None and e is not None and c > ELIGIBLE_FACTOR * e:
            out.append(f"{what} {100 * c:.1f} cm over 1.05 × eq. 9's {100 * e:.1f}")
    c, raw = cell.mean("ranging_rmse_m", "catoa"), cell.mean("ranging_rmse_m", "raw")
    if c is not None and raw is not None and c >= raw:
        out.append(f"ranging {100 * c:.1f} cm not below raw's {100 * raw:.1f}")
    if cell.failures("catoa") > cell.failures("catoa-eq9"):
        out.append(f"{cell.failures('catoa')} failed runs against eq. 9's {cell.failures('catoa-eq9')}")
    return out


def main():
    cells = collect()
    labels = list(cells[FITS[0]])
    lines = ["# Round 3 of the cold start's defaults: the link term fixed or estimated", "",
             "Made by `python3 scripts/cold-start-defaults-round3.py` from the sweeps' rows.csv.",
             "The rule is docs/cold-start.md's (Defaults by evidence, Round 3), written before",
             "the sweeps ran. Ranging RMSE in cm, means over each cell's seeds; m_V is the mean",
             "of catoa/oracle over the cell's runs.", "",
             "| cell | fixed: catoa | estimated: catoa | catoa-eq9 | raw | fixed: m_V | estimated: m_V |",
             "|---|---|---|---|---|---|---|"]  # fmt: skip
    for label in labels:
        a, b = cells[FITS[0]][label], cells[FITS[1]].get(label)
        cm = lambda v: "–" if v is None else f"{100 * v:.1f}"
        ratio = lambda v: "–" if v is None else f"{v:.2f}"
        lines.append(
            f"| {label} | {cm(a.mean('ranging_rmse_m', 'catoa'))} | "
            f"{cm(b.mean('ranging_rmse_m', 'catoa') if b else None)} | "
            f"{cm(a.mean('ranging_rmse_m', 'catoa-eq9'))} | {cm(a.mean('ranging_rmse_m', 'raw'))} | "
            f"{ratio(a.m_v())} | {ratio(b.m_v() if b else None)} |"
        )
    lines += ["", "## The rule", ""]
    scores = {}
    for fit in FITS:
        missing = [l for l in labels if l not in cells[fit]]
        failed = [(l, t) for l in labels if l in cells[fit] for t in checks(cells[fit][l])]
        mvs = [cells[fit][l].m_v() for l in labels if l in cells[fit]]
        score = sum(v for v in mvs if v is not None) / len(mvs)
        eligible = not failed and not missing
        scores[fit] = (score, eligible)
        lines.append(f"- {fit}: mean m_V {score:.3f} over {len(mvs)} cells; "
                     f"{'eligible' if eligible else f'not eligible ({len(failed)} checks fail)'}")  # fmt: skip
        for l, t in failed[:8]:
            lines.append(f"  - {l}: {t}")
    (sa, ea), (sb, eb) = scores[FITS[0]], scores[FITS[1]]
    if eb and (not ea or sb < (1 - TIE) * sa):
        verdict = "the rule chooses the estimated link term"
    else:
        verdict = "the rule keeps the fixed 3 cm link term"
    lines += ["", f"**Verdict:** {verdict}.", ""]
    out = SWEEPS / "cold-start-defaults-round3" / "verdict.md"
    out.write_text("\n".join(lines))
    print("\n".join(lines[-(len(FITS) + 6):]))
    print(f"-> {out}")


if __name__ == "__main__":
    main()
