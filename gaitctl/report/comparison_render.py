"""A Comparison as Markdown, CSV, LaTeX and PNG (median best so far, or an online learner's
moving mean of its last trials, IQR band, per problem).

The tables are written with the standard library: pandas' to_latex needs jinja2 and pandas is
an optional extra, and a tabular is a few lines.
"""

from __future__ import annotations

import csv
import io
import re
from pathlib import Path

import numpy as np

from gaitctl.runs.online import RECENT

from .comparison import BEST, RECENT_MEAN, Comparison, Curve, Pair, Rank
from .render import integer_ticks, legend_below, markdown_table, score_label

RANK_HEADS = ("problem", "trials", "optimiser", "runs", "median best", "IQR best", "median regret of measured best",
              "median P_LR", "mean rank")
RECENT_HEADS = ("problem", "trials", "optimiser", "runs", f"median mean of last {RECENT}",
                f"IQR mean of last {RECENT}", "median P_LR", "mean rank")
PAIR_HEADS = ("problem", "trials", "optimiser A", "optimiser B", "U", "p (two-sided)")

# Each way a run is judged, with its own table: an online learner by its recent mean (comparison.py).
_INTRO = {BEST: "Best score at the end of each run: median and inter-quartile range over seeds; regret = optimum - "
                "best measured score (on a noisy robot the noise is in it, so it can be below 0); P_LR = mean score "
                "over a run's trials; rank 1 = best among every run of the problem.",
          RECENT_MEAN: f"Online learners, judged by the mean score of each run's last {RECENT} trials (its best "
                       "trial is one lucky step): median and inter-quartile range over seeds; P_LR = mean score "
                       "over a run's trials; rank 1 = best among the online learners' runs of the problem."}
_TESTED_ON = {BEST: "the runs' best scores", RECENT_MEAN: f"the runs' means of their last {RECENT} trials"}
_TEX_INTRO = {BEST: "best score at the end of each run over seeds; rank 1 = best",
              RECENT_MEAN: f"online learners: mean of each run's last {RECENT} trials over seeds; rank 1 = best"}


def _number(value: float | None) -> str:
    return "" if value is None else f"{value:.4g}"


def _rank_cells(r: Rank, between: str = " .. ") -> list[str]:
    regret = [_number(r.median_regret)] if r.statistic == BEST else []
    return [r.problem, str(r.budget), r.optimiser, str(r.runs), _number(r.median),
            f"{_number(r.q25)}{between}{_number(r.q75)}", *regret, _number(r.median_p_lr), f"{r.mean_rank:.2f}"]


def _pair_cells(pairs: list[Pair]) -> list[list[str]]:
    return [[p.problem, str(p.budget), p.first, p.second, f"{p.u:g}", f"{p.p:.3g}"] for p in pairs]


def _judged(comparison: Comparison):
    """(statistic, its ranks, its pairs) for each way some of the runs are judged, best first."""
    for statistic in (BEST, RECENT_MEAN):
        ranks = [r for r in comparison.ranks if r.statistic == statistic]
        if ranks:
            yield statistic, ranks, [p for p in comparison.pairs if p.statistic == statistic]


def markdown(comparison: Comparison) -> str:
    unit = f" (scores in {comparison.score_unit})" if comparison.score_unit else ""
    units = "; ".join(f"{problem}: {found}" for problem, found in comparison.problem_units.items() if found)
    blocks = [[f"## Optimisers compared{unit}"],
              *([[f"Scores in {units}."]] if units and not comparison.score_unit else [])]
    judged = list(_judged(comparison))
    if any(statistic == BEST for statistic, _, _ in judged):
        blocks += [["Median best score, the optimisers side by side (the best of each row in bold):"],
                   [medians_side_by_side(comparison).strip()]]
    for statistic, ranks, _ in judged:
        blocks += [[_INTRO[statistic]],
                   markdown_table(RANK_HEADS if statistic == BEST else RECENT_HEADS, [_rank_cells(r) for r in ranks])]
    for statistic, _, pairs in judged:
        if pairs:
            blocks += [[f"### Mann-Whitney U, two-sided, on {_TESTED_ON[statistic]}"],
                       markdown_table(PAIR_HEADS, _pair_cells(pairs))]
    blocks += [[f"Not ranked together: {note}."] for note in comparison.notes]
    blocks += [[f"not compared: {run} ({why})"] for run, why in comparison.skipped]
    return "\n\n".join("\n".join(block) for block in blocks) + "\n"


def medians_side_by_side(comparison: Comparison) -> str:
    """The median best of every optimiser side by side, a row per problem and budget, the
    best of each row in bold (scores are higher-better): the paper-style summary table."""
    ranks = [r for r in comparison.ranks if r.statistic == BEST]
    optimisers = list(dict.fromkeys(c.optimiser for c in comparison.curves if c.statistic == BEST))  # the runs' order
    rows = []
    for problem, budget in dict.fromkeys((r.problem, r.budget) for r in ranks):
        found = {r.optimiser: r.median for r in ranks if (r.problem, r.budget) == (problem, budget)}
        best = max(found.values())
        rows.append([problem, str(budget), *(("**{}**" if found[o] == best else "{}").format(_number(found[o]))
                                             if o in found else "" for o in optimisers)])
    return "\n".join(markdown_table(("problem", "trials", *optimisers), rows)) + "\n"


def _csv(heads, rows) -> str:
    out = io.StringIO()
    writer = csv.writer(out, lineterminator="\n")
    writer.writerow(heads)
    writer.writerows(rows)
    return out.getvalue()


def ranks_csv(comparison: Comparison) -> str:
    """One row per optimiser; an online learner's in the *_recent_mean columns, another's in the *_best ones."""
    heads = ("problem", "trials", "optimiser", "runs", "median_best", "q25_best", "q75_best",
             "median_regret_of_measured_best", "median_recent_mean", "q25_recent_mean", "q75_recent_mean",
             "median_p_lr", "mean_rank")

    def cells(r: Rank) -> list:
        values = [r.median, r.q25, r.q75]
        if r.statistic == BEST:
            return [*values, "" if r.median_regret is None else r.median_regret, "", "", ""]
        return ["", "", "", "", *values]

    return _csv(heads, [[r.problem, r.budget, r.optimiser, r.runs, *cells(r), r.median_p_lr, r.mean_rank]
                        for r in comparison.ranks])


def pairs_csv(comparison: Comparison) -> str:
    return _csv(("problem", "trials", "optimiser_a", "optimiser_b", "u", "p", "statistic"),
                [[p.problem, p.budget, p.first, p.second, p.u, p.p, p.statistic] for p in comparison.pairs])


def curves_csv(comparison: Comparison) -> str:
    return _csv(("problem", "trials", "optimiser", "trial", "runs", "median", "q25", "q75", "statistic"),
                [[c.problem, c.budget, c.optimiser, i + 1, n, m, lo, hi, c.statistic]
                 for c in comparison.curves for i, (n, m, lo, hi) in enumerate(zip(c.runs, c.median, c.q25, c.q75))])


_LATEX_SPECIAL = {"\\": r"\textbackslash{}", "&": r"\&", "%": r"\%", "$": r"\$", "#": r"\#", "_": r"\_",
                  "{": r"\{", "}": r"\}", "~": r"\textasciitilde{}", "^": r"\textasciicircum{}"}


def _tex(text: str) -> str:
    """`text` for a LaTeX cell: special characters escaped, and a number's minus sign in math
    mode, so that a range of negative numbers, -0.08--0.03, is not typeset with an em dash."""
    escaped = "".join(_LATEX_SPECIAL.get(c, c) for c in text)
    return re.sub(r"(^|(?<=--))-(?=\d)", "$-$", escaped)


def _tabular(heads, rows, align: str) -> list[str]:
    lines = [rf"\begin{{tabular}}{{{align}}}", r"\hline", " & ".join(map(_tex, heads)) + r" \\", r"\hline"]
    lines += [" & ".join(map(_tex, row)) + r" \\" for row in rows]
    return lines + [r"\hline", r"\end{tabular}"]


def latex(comparison: Comparison) -> str:
    lines = []
    judged = list(_judged(comparison))
    for statistic, ranks, _ in judged:
        heads = RANK_HEADS if statistic == BEST else RECENT_HEADS
        lines += [*([""] if lines else []), f"% {_TEX_INTRO[statistic]}",
                  *_tabular(heads, [_rank_cells(r, "--") for r in ranks], "lrlr" + "r" * (len(heads) - 4))]
    for statistic, _, pairs in judged:
        if pairs:
            lines += ["", f"% Mann-Whitney U, two-sided, on {_TESTED_ON[statistic]}",
                      *_tabular(PAIR_HEADS, _pair_cells(pairs), "lrllrr")]
    lines += [f"% not ranked together: {note}" for note in comparison.notes]
    lines += [f"% not compared: {run} ({why})" for run, why in comparison.skipped]
    return "\n".join(lines) + "\n"


def _prefix_of(short: list[float], long: list[float]) -> bool:
    return len(short) <= len(long) and np.array_equal(short, long[:len(short)], equal_nan=True)


_CURVE = {BEST: "best so far", RECENT_MEAN: f"mean of the last {RECENT} trials"}


def _curve_words(curves: list[Curve]) -> tuple[str, str]:
    """A problem's y label and what its title says the curves are: best so far, an online
    learner's mean of its last trials, or both (each online curve's legend then says so)."""
    found = {c.statistic for c in curves}
    if found == {BEST}:
        return _CURVE[BEST], _CURVE[BEST]
    if found == {RECENT_MEAN}:
        return f"mean of last {RECENT} trials", _CURVE[RECENT_MEAN]
    return f"best so far; online: mean of last {RECENT}", f"best so far, online learners' {_CURVE[RECENT_MEAN]}"


def figures(comparison: Comparison, folder: Path) -> list[Path]:
    """One PNG per problem: each optimiser's median best so far (an online learner's median
    moving mean of its last trials), its IQR shaded."""
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib.figure import Figure

    folder.mkdir(parents=True, exist_ok=True)
    made = []
    for problem in dict.fromkeys(c.problem for c in comparison.curves):
        curves = [c for c in comparison.curves if c.problem == problem]
        budgets = sorted({c.budget for c in curves}, reverse=True)
        colours = {name: f"C{i}" for i, name in enumerate(dict.fromkeys(c.optimiser for c in curves))}
        figure = Figure(figsize=(6.4, 4.2), dpi=100, layout="constrained")
        axes = figure.subplots()
        longest = {}
        for curve in curves:
            if len(curve.median) > len(longest.get(curve.optimiser, ())):
                longest[curve.optimiser] = curve.median
        read_at = set()
        for curve in curves:  # an optimiser keeps its colour; a shorter budget of other runs is dashed
            if _prefix_of(curve.median, longest[curve.optimiser]):
                if len(curve.median) < len(longest[curve.optimiser]):
                    read_at.add(len(curve.median))  # the same curve, read after fewer trials (--at)
                    continue
            x = range(1, len(curve.median) + 1)
            shorter = any(len(c.median) > len(curve.median) and c.optimiser == curve.optimiser for c in curves)
            label = f"{curve.optimiser}, {curve.budget} trials" if shorter else curve.optimiser
            if curve.statistic == RECENT_MEAN and len({c.statistic for c in curves}) > 1:
                label += f" (mean of last {RECENT})"
            style = ("-", "--", ":", "-.")[min(budgets.index(curve.budget), 3)]
            steps = curve.statistic == BEST  # a best so far holds until a better trial; a moving mean moves
            axes.plot(x, curve.median, style, color=colours[curve.optimiser], linewidth=2, label=label,
                      drawstyle="steps-post" if steps else "default")
            axes.fill_between(x, curve.q25, curve.q75, color=colours[curve.optimiser], alpha=0.15, linewidth=0,
                              step="post" if steps else None)
        for count in sorted(read_at):
            axes.axvline(count, color="0.4", linestyle=":", linewidth=1)
            axes.annotate(f"{count} trials", (count, 1), xycoords=("data", "axes fraction"), xytext=(3, -12),
                          textcoords="offset points", fontsize=8, color="0.3")
        axes.set_xlabel("trials evaluated")
        y_label, what = _curve_words(curves)
        axes.set_ylabel(score_label(comparison.unit_of(problem), y_label))
        seeds = max(max(c.runs) for c in curves)
        title = f"{problem}: median {what} over {seeds} seeds"
        band = "inter-quartile range shaded"  # on a line of its own where one line would run off the figure
        axes.set_title(f"{title}, {band}" if len(title) + len(band) < 80 else f"{title},\n{band}", fontsize=10)
        integer_ticks(axes)
        axes.grid(alpha=0.3)
        legend_below(figure, axes)
        path = folder / f"{problem}.png"
        figure.savefig(path)
        made.append(path)
    return made


def write(comparison: Comparison, folder: Path) -> list[Path]:
    """Every table (md, csv, tex) and figure into `folder`; the paths written."""
    folder.mkdir(parents=True, exist_ok=True)
    texts = {"comparison.md": markdown(comparison), "ranks.csv": ranks_csv(comparison),
             "pairs.csv": pairs_csv(comparison), "curves.csv": curves_csv(comparison),
             "comparison.tex": latex(comparison)}
    for name, text in texts.items():
        (folder / name).write_text(text)
    return [folder / name for name in texts] + figures(comparison, folder)
