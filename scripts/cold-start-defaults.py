#!/usr/bin/env python3
"""The cold-start defaults study's table, and its rule applied (docs/cold-start.md,
"Defaults by evidence").

    python3 scripts/cold-start-defaults.py results/sweeps/cold-start-defaults

reads the merged sweep's rows.csv (every run's RMSE per method, and `fit_failures.<method>`)
and writes table.md beside it: per cell (layout family × node count × NLOS fraction) each
method's mean ranging and localization RMSE with its 95 % interval (Student t over the cell's
seeds), each cold start's mean ratio to the oracle in the same run, failures, the rule's
verdict (when the sweep holds candidates beside catoa and catoa-eq9) and the issue's bounds
on catoa: at most 1.05 × catoa-eq9, and catoa < shalaby2023 < raw, in every cell. It reads
any sweep of that grid with at least raw, shalaby2023, catoa, catoa-eq9 and the oracle.
Standard library only; it reports what the sweep computed.
"""

import csv
import math
import sys
from collections import OrderedDict
from pathlib import Path

# The candidates of the rule, and how many of the robust fit's parts each keeps.
CANDIDATES = OrderedDict(
    [
        ("catoa", 4),
        ("catoa-no-prior", 3),
        ("catoa-no-screen", 3),
        ("catoa-squared", 3),
        ("catoa-no-link", 3),
        ("catoa-eq9", 0),
    ]
)
SINGLE_PART_ABLATIONS = ["catoa-no-prior", "catoa-no-screen", "catoa-squared", "catoa-no-link"]
ALL_METHODS = ["raw", "shalaby2023"] + list(CANDIDATES) + ["oracle"]
CELL_KEYS = ["nodes.placement.kind", "nodes.count", "radio.channel.nlos_probability"]
# Student t 97.5 % quantiles by degrees of freedom (published tables); 1.96 beyond 30.
T975 = [
    float("nan"), 12.706, 4.303, 3.182, 2.776, 2.571, 2.447, 2.365, 2.306, 2.262, 2.228,
    2.201, 2.179, 2.160, 2.145, 2.131, 2.120, 2.110, 2.101, 2.093, 2.086,
    2.080, 2.074, 2.069, 2.064, 2.060, 2.056, 2.052, 2.048, 2.045, 2.042,
]  # fmt: skip
ELIGIBLE_FACTOR = 1.05  # rule 1
TIE = 0.01  # rule 2


def mean_ci(values):
    """Mean and the half-width of its 95 % interval."""
    n = len(values)
    if n == 0:
        return float("nan"), float("nan")
    mean = sum(values) / n
    if n < 2:
        return mean, float("nan")
    sd = math.sqrt(sum((v - mean) ** 2 for v in values) / (n - 1))
    t = T975[n - 1] if n - 1 < len(T975) else 1.96
    return mean, t * sd / math.sqrt(n)


def read_cells(rows_csv):
    """Rows grouped by cell, in the sweep's order."""
    cells = OrderedDict()
    with open(rows_csv, newline="") as f:
        for row in csv.DictReader(f):
            key = tuple(row[k] for k in CELL_KEYS)
            cells.setdefault(key, []).append(row)
    return cells


def number(row, column):
    v = row.get(column, "")
    return float(v) if v not in ("", None) else None


def methods_in(rows_csv):
    """The methods the sweep scored, in ALL_METHODS's order."""
    with open(rows_csv, newline="") as f:
        header = next(csv.reader(f))
    return [m for m in ALL_METHODS if f"ranging_rmse_m.{m}" in header]


def cell_stats(rows, methods):
    """Per method: ranging and localization RMSE (m), ratio to the oracle, failed runs."""
    out = {}
    for m in methods:
        ranging, localization, ratio, failed = [], [], [], 0
        for r in rows:
            rmse = number(r, f"ranging_rmse_m.{m}")
            if rmse is None or number(r, f"fit_failures.{m}"):
                failed += 1
                continue
            ranging.append(rmse)
            loc = number(r, f"localization_rmse_m.{m}")
            if loc is not None:
                localization.append(loc)
            oracle = number(r, "ranging_rmse_m.oracle")
            if oracle:
                ratio.append(rmse / oracle)
        out[m] = {
            "ranging": mean_ci(ranging),
            "localization": mean_ci(localization),
            "ratio": mean_ci(ratio),
            "failed": failed,
        }
    return out


def cm(mean_half):
    mean, half = mean_half
    if math.isnan(mean):
        return "—"
    return f"{100 * mean:.1f} ± {100 * half:.1f}" if not math.isnan(half) else f"{100 * mean:.1f}"


def ratio_text(mean_half):
    mean, half = mean_half
    return "—" if math.isnan(mean) else f"{mean:.2f} ± {half:.2f}"


def apply_rule(stats, candidates):
    """The rule of docs/cold-start.md, "Defaults by evidence", over every cell."""
    eq9 = "catoa-eq9"
    eq9_failed = sum(s[eq9]["failed"] for s in stats.values())
    verdict = OrderedDict()
    for v in candidates:
        breaches = []
        for cell, s in stats.items():
            for metric in ("ranging", "localization"):
                mine, ref = s[v][metric][0], s[eq9][metric][0]
                if math.isnan(mine) or mine > ELIGIBLE_FACTOR * ref:
                    breaches.append((cell, metric, mine, ref))
        failed = sum(s[v]["failed"] for s in stats.values())
        ratios = [s[v]["ratio"][0] for s in stats.values()]
        score = sum(ratios) / len(ratios) if all(not math.isnan(r) for r in ratios) else float("nan")
        verdict[v] = {
            "eligible": not breaches and failed <= eq9_failed,
            "breaches": breaches,
            "failed": failed,
            "score": score,
        }
    eligible = [v for v in candidates if verdict[v]["eligible"]]
    best = min(verdict[v]["score"] for v in eligible)
    tied = [v for v in eligible if verdict[v]["score"] <= best * (1 + TIE)]
    default = min(tied, key=lambda v: (CANDIDATES[v], verdict[v]["score"]))
    second_round = [
        v
        for v in SINGLE_PART_ABLATIONS
        if v in verdict and verdict[v]["eligible"] and verdict[v]["score"] < verdict["catoa"]["score"]
    ]
    return verdict, default, tied, second_round


def cell_name(cell):
    kind, count, nlos = cell
    return f"{kind} {count} {100 * float(nlos):.0f} %"


def table(stats, metric, title, formatter, methods):
    lines = [f"### {title}", "", "| cell | " + " | ".join(methods) + " |"]
    lines.append("|---" * (len(methods) + 1) + "|")
    for cell, s in stats.items():
        lines.append(f"| {cell_name(cell)} | " + " | ".join(formatter(s[m][metric]) for m in methods) + " |")
    return lines + [""]


def bounds(stats):
    """The issue's bounds on catoa, per cell: the cells where one fails."""
    broken = []
    for cell, s in stats.items():
        for metric in ("ranging", "localization"):
            catoa, eq9, shalaby, raw = (s[m][metric][0] for m in ("catoa", "catoa-eq9", "shalaby2023", "raw"))
            if not catoa <= ELIGIBLE_FACTOR * eq9:
                broken.append(f"{cell_name(cell)} {metric}: catoa {100 * catoa:.1f} > 1.05 × eq. 9 {100 * eq9:.1f} cm")
            if not catoa < shalaby < raw:
                broken.append(
                    f"{cell_name(cell)} {metric}: catoa {100 * catoa:.1f}, shalaby2023 {100 * shalaby:.1f}, "
                    f"raw {100 * raw:.1f} cm (not catoa < shalaby2023 < raw)"
                )
    return broken


def verdict_lines(stats, candidates):
    verdict, default, tied, second_round = apply_rule(stats, candidates)
    lines = [
        "## The rule's verdict",
        "",
        "| candidate | parts | mean m_V (RMSE / oracle) | failed runs | cells over 1.05 × eq. 9 | eligible |",
        "|---|---|---|---|---|---|",
    ]
    for v, r in verdict.items():
        lines.append(
            f"| {v} | {CANDIDATES[v]} | {r['score']:.3f} | {r['failed']} | {len(r['breaches'])} | "
            f"{'yes' if r['eligible'] else 'no'} |"
        )
    lines += ["", f"**Default: `{default}`** (tied within 1 %: {', '.join(tied)})."]
    if len(second_round) >= 2:
        lines.append(f"Rule 3 calls a second round without all of: {', '.join(second_round)}.")
    else:
        lines.append("Rule 3's second round is not called (fewer than two single-part ablations beat the whole fit).")
    lines.append("")
    for v, r in verdict.items():
        if r["breaches"]:
            worst = sorted(r["breaches"], key=lambda b: -(b[2] / b[3] if b[3] else float("inf")))[:5]
            text = "; ".join(f"{cell_name(c)} {m} {100 * a:.1f} vs {100 * b:.1f} cm" for c, m, a, b in worst)
            lines.append(f"- {v}: {len(r['breaches'])} breaches, the worst: {text}")
    return lines + [""]


def report(stats, methods):
    candidates = [m for m in CANDIDATES if m in methods]
    lines = [
        "# The cold start's defaults, by evidence",
        "",
        "Made by `python3 scripts/cold-start-defaults.py DIR` from DIR's rows.csv. A cell is one",
        "layout family, node count and NLOS fraction; each entry is the mean over its seeds ± the",
        "half-width of its 95 % interval (Student t). The rule is docs/cold-start.md's, written",
        "before the study ran.",
        "",
    ]
    if len(candidates) > 2:
        lines += verdict_lines(stats, candidates)
    broken = bounds(stats)
    lines += ["## catoa's bounds: ≤ 1.05 × catoa-eq9, and catoa < shalaby2023 < raw, in every cell", ""]
    lines += [f"- {b}" for b in broken] or ["All hold."]
    lines += [f"", f"{len(broken)} of {4 * len(stats)} cell checks fail.", ""]
    lines += table(stats, "ranging", "Ranging RMSE, cm", cm, methods)
    lines += table(stats, "localization", "Localization RMSE, cm", cm, methods)
    lines += table(stats, "ratio", "Ranging RMSE over the oracle's (m_V)", ratio_text, candidates)
    failed = [(c, m, s[m]["failed"]) for c, s in stats.items() for m in methods if s[m]["failed"]]
    lines += ["### Failed fits (runs not scored)", ""]
    lines += [f"- {cell_name(c)}: {m} {n}" for c, m, n in failed] or ["None."]
    return "\n".join(lines) + "\n"


def main():
    if len(sys.argv) != 2:
        sys.exit("usage: cold-start-defaults.py SWEEP_DIR (the merged sweep, with rows.csv)")
    d = Path(sys.argv[1])
    rows_csv = d / "rows.csv"
    if not rows_csv.is_file():
        sys.exit(f"{rows_csv}: no such file (run and merge the sweep first)")
    methods = methods_in(rows_csv)
    missing = [m for m in ("raw", "shalaby2023", "catoa", "catoa-eq9", "oracle") if m not in methods]
    if missing:
        sys.exit(f"{rows_csv}: no column for {', '.join(missing)} (the study needs them)")
    stats = OrderedDict((cell, cell_stats(rows, methods)) for cell, rows in read_cells(rows_csv).items())
    text = report(stats, methods)
    (d / "table.md").write_text(text)
    print(text.split("### Ranging")[0], end="")
    print(f"-> {d / 'table.md'}")


if __name__ == "__main__":
    main()
