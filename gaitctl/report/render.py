"""Renderers: each turns RunReports into text or a figure and nothing more."""

from __future__ import annotations

import csv
import io
import json
from pathlib import Path

from gaitctl.core.paramtext import format_params
from gaitctl.runs.online import RECENT

from .extract import RunReport

FIXED_COLUMNS = ("run", "optimiser", "status", "trials")


def _heads(reports: list[RunReport]) -> tuple[str, str]:
    """The score's and the parameters' column heads: a run's best trial, or an online run's
    mean of its last trials and its final parameters (gaitctl/runs/online.py); a line break where a
    narrow table may break the head."""
    online = {r.online for r in reports}
    if online == {True}:
        return f"mean of\nlast {RECENT}", "final parameters"
    if True in online:
        return f"best score\n(online: mean\nof last {RECENT})", "best parameters\n(online: final)"
    return "best\nscore", "best parameters"


def shared_unit(reports: list[RunReport]) -> str | None:
    """The score unit every run shares ("" when none names one), or None when they differ."""
    units = {r.score_unit for r in reports}
    return next(iter(units)) if len(units) == 1 else None


def columns(reports: list[RunReport]) -> tuple[str, ...]:
    """The Markdown table's heads: the score's unit in the score columns when the runs share one,
    else a column of each run's unit."""
    score, params = _heads(reports)
    unit = shared_unit(reports)
    suffix = f" ({unit})" if unit else ""
    return (*FIXED_COLUMNS, score.replace("\n", " ") + suffix, "confirmed" + suffix, params.replace("\n", " "),
            *(("score unit",) if unit is None else ()))


def score_cell(report: RunReport) -> str:
    """The best score, or an online run's recent mean (with its count when short of RECENT)."""
    if not report.online:
        return f"{report.best['score']:.4g}" if report.best else ""
    recent = report.recent
    if not recent:
        return ""
    return f"{recent['mean']:.4g}" + (f" (of {recent['trials']})" if recent["trials"] < RECENT else "")


def _params(report: RunReport, separator: str = ", ") -> str:
    params = report.result_params
    return format_params(params, report.units, separator) if params else ""


def _confirmed(report: RunReport, lines: bool = False) -> str:
    """"mean ± std (n=N)"; with `lines`, n on a line of its own."""
    c = report.confirm
    if not c or not c["n"]:
        return ""
    shown = f"{c['mean']:.4g} ± {c['std']:.2g}"
    return f"{shown}\nn={c['n']}" if lines else f"{shown} (n={c['n']})"


def short_names(runs: list[str]) -> dict[str, str]:
    """Each run path cut to the components that tell it from the others: the common leading
    folders go (they are named once, in the title); a lone run keeps its last folder."""
    parts = [Path(r).parts for r in runs]
    common = 0
    while all(len(p) > common + 1 for p in parts) and len({p[common] for p in parts}) == 1:
        common += 1
    return {run: str(Path(*p[common:])) for run, p in zip(runs, parts)}


def with_short_names(markdown: str, runs: list[str]) -> str:
    """A paper's Markdown tables for the terminal: each cell that is one of `runs` shows its
    short name, as the summary table above them does (a terminal table cuts a long path to
    its first letters, the part every run shares)."""
    for run, name in sorted(short_names(runs).items(), key=lambda item: -len(item[0])):
        markdown = markdown.replace(f"| {run} |", f"| {name} |")
    return markdown


def subject(runs: list[str]) -> str:
    """What a report is of, for its title: the run itself when there is one, else the folder
    holding them all, which their short names are relative to ("" when none holds them all)."""
    if len(runs) == 1:
        return runs[0]
    names = short_names(runs)
    first = runs[0]
    cut = len(Path(first).parts) - len(Path(names[first]).parts)
    return str(Path(*Path(first).parts[:cut])) if cut else ""


def rows(reports: list[RunReport]) -> list[tuple[str, ...]]:
    units = shared_unit(reports) is None
    return [(r.run, r.optimiser, r.status, f"{r.completed}/{r.budget}", score_cell(r), _confirmed(r), _params(r),
             *((r.score_unit,) if units else ())) for r in reports]


def markdown_table(heads, rows) -> list[str]:
    """A markdown table's lines; a "|" inside a cell (|F_t|/N) is escaped, or it would end the
    cell, and a line break is written as a space, or it would end the row."""
    def cell(value) -> str:
        return " ".join(str(value).split("\n")).replace("|", "\\|")

    return (["| " + " | ".join(heads) + " |", "|" + "---|" * len(heads)]
            + ["| " + " | ".join(cell(value) for value in row) + " |" for row in rows])


def markdown(reports: list[RunReport]) -> str:
    return "\n".join(markdown_table(columns(reports), rows(reports))) + "\n"


def csv_text(reports: list[RunReport]) -> str:
    """One row per run. Its parameters: a run's best trial's under their own names; an online
    run's final ones under final_NAME, its best trial (one lucky step) only as best_trial and
    best_score."""
    names = sorted({n for r in reports if not r.online for n in (r.best["params"] if r.best else {})})
    finals = sorted({n for r in reports if r.online for n in (r.final or {})})
    out = io.StringIO()
    writer = csv.writer(out, lineterminator="\n")
    writer.writerow(["run", "name", "optimiser", "status", "trials", "completed", "best_trial", "best_score",
                     "confirm_mean", "confirm_std", "confirm_n", "online_recent_mean", "online_recent_trials",
                     "score_unit", *names, *(f"final_{n}" for n in finals)])
    for r in reports:
        best, c, recent = r.best or {}, r.confirm or {}, r.recent or {}
        params, final = ({}, r.final or {}) if r.online else (best.get("params", {}), {})
        writer.writerow([r.run, r.name, r.optimiser, r.status, r.trials, r.completed, best.get("trial", ""),
                         best.get("score", ""), c.get("mean", ""), c.get("std", ""), c.get("n", ""),
                         recent.get("mean", ""), recent.get("trials", ""), r.score_unit,
                         *[_cell(params.get(n)) for n in names], *[_cell(final.get(n)) for n in finals]])
    return out.getvalue()


def trials_csv(runs) -> str:
    """Every trial of every run (gaitctl.load_run's runs): run, trial, one column per
    parameter (the union over the runs, in first-seen order), then score, status and timing,
    then what the robot observed (`obs_NAME`, the union over the runs)."""
    from .run import TRIAL_COLUMNS, observed_columns

    names = list(dict.fromkeys(n for run in runs for n in run.recipe["space"]["dimensions"]))
    rows = [(run, row) for run in runs for row in run.trial_rows(observations=True)]
    columns = [*TRIAL_COLUMNS[:1], *names, *TRIAL_COLUMNS[1:], *observed_columns([row for _, row in rows])]
    out = io.StringIO()
    writer = csv.writer(out, lineterminator="\n")
    writer.writerow(["run", *columns])
    for run, row in rows:
        writer.writerow([str(run.path), *(_cell(row.get(c)) for c in columns)])
    return out.getvalue()


def _cell(value) -> str:
    """A CSV cell: structured parameters (lists, mappings) as JSON, None as empty."""
    if value is None:
        return ""
    return json.dumps(value) if isinstance(value, (list, dict)) else str(value)


def json_text(reports: list[RunReport]) -> str:
    return json.dumps({"runs": [r.as_json() for r in reports]}, indent=2) + "\n"


def _pieces(text: str, separators: str | tuple[str, ...]) -> list[str]:
    """`text` cut after each of `separators` (the characters of a string, or the strings of a
    tuple), the separator kept at the end of its piece."""
    for separator in separators:
        text = text.replace(separator, separator + "\0")
    return [piece for piece in text.split("\0") if piece]


def _wrap(text: str, width: int, separators: str | tuple[str, ...] = "/", finer: str = "-_") -> str:
    """`text` broken into lines of at most `width` after its separators (path slashes), and
    after the `finer` ones (hyphens, underscores) only inside a piece still too long, so a
    narrow cell breaks between the words of a name, never inside a word."""
    pieces = [fine for piece in _pieces(text, separators)
              for fine in (_pieces(piece, finer) if len(piece) > width else [piece])]
    lines, line = [], ""
    for piece in pieces:
        if line and len(line) + len(piece.rstrip()) > width:
            lines.append(line.rstrip())
            line = ""
        line += piece
    return "\n".join(lines + [line])


CLAUSE = (", ",)  # a structured parameter's summary breaks between its clauses


def _wrap_lines(cell: str, width: int) -> str:
    """Each line of a parameters cell broken between its clauses where it is wider than `width`,
    and between the words of a clause still too wide."""
    return "\n".join(_wrap(line, width, CLAUSE, " ") for line in cell.split("\n"))


def _longest_word(cells: list[str], separators: str) -> int:
    """The longest piece a cell may not be broken inside: a word between spaces and `separators`."""
    return max(len(word) for cell in cells for piece in cell.split() for word in _pieces(piece, separators))


def _longest_line(cells: list[str]) -> int:
    return max(len(line) for cell in cells for line in cell.split("\n"))


def _fit(natural: list[int], least: list[int], width: int, order: tuple[int, ...]) -> list[int]:
    """Column widths: natural ones if they fit, else the columns in `order` are narrowed,
    one after the other, down to their least widths."""
    widths = list(natural)
    excess = sum(widths) - width
    for i in order:
        if excess <= 0:
            break
        cut = min(excess, max(0, widths[i] - least[i]))
        widths[i] -= cut
        excess -= cut
    return widths


def _narrow_confirmed(cell: str) -> str:
    """"mean ± std / n=N" as three lines: mean, "± std", n."""
    return cell.replace(" ±", "\n±", 1)


GAP = 2  # columns between two cells: their padding collapsed to one space, and the rule's


def rich_table(reports: list[RunReport], width: int = 80):
    """The terminal table, fitted to `width` columns without cutting a word or a number: runs
    named by what tells them apart and broken between their folders, optimiser names, statuses
    and numbers whole, parameters one per line. A table that fits no narrower is wider than
    `width` (print it with crop=False), never cut."""
    from rich import box
    from rich.table import Table

    names = short_names([r.run for r in reports])
    named = subject([r.run for r in reports])
    shared = shared_unit(reports)
    unit = f"scores in {shared}" if shared else ""
    title = "gaitctl report" + (f": {named}" if named else "") + (f" ({unit})" if unit else "")
    cells = [[names[r.run], r.optimiser, f"{r.status}\n{r.completed}/{r.budget}",
              _with_unit(score_cell(r), r, shared).replace(" (", "\n("), _confirmed(r, lines=True), _params(r, "\n")]
             for r in reports]
    score, params = _heads(reports)
    heads = ["run", "optimiser", "status\ntrials", score, "confirmed\nmean ± std", params]
    columns = [[head, *(row[i] for row in cells)] for i, head in enumerate(heads)]
    natural = [_longest_line(column) for column in columns]
    # The narrowest each column can go with every word whole: a run's path between its folders,
    # the confirmation as mean, "± std" and n on lines of their own. Rich's own collapsing
    # narrows the widest columns evenly, below their longest word, so the widths are set here.
    whole = [_longest_word(columns[0], "/"), *natural[1:4],
             _longest_line(["confirmed", *(_narrow_confirmed(row[4]) for row in cells)]), natural[5]]
    # When that is too wide: a structured parameter's summary broken between its clauses; then
    # a folder's or an optimiser's name broken between its words; last, parameters between theirs.
    clauses = [*whole[:5], max(len(piece.rstrip()) for cell in columns[5] for line in cell.split("\n")
                                for piece in _pieces(line, CLAUSE))]
    words = [_longest_word(columns[0], "/-_"), _longest_word(columns[1], "_"), *clauses[2:5],
             _longest_word(columns[5], "")]
    room = width - GAP * (len(heads) - 1)
    widths = _fit(_fit(_fit(natural, whole, room, order=(0, 4)), clauses, room, order=(5,)), words, room,
                  order=(0, 1, 5))
    table = Table(title=title, box=box.SIMPLE_HEAD, show_edge=False, pad_edge=False, collapse_padding=True,
                  title_justify="left", width=sum(widths) + GAP * (len(heads) - 1))
    for i, head in enumerate(heads):
        table.add_column(head, width=widths[i], no_wrap=i in (1, 2, 3), overflow="fold",
                         justify="right" if i in (3, 4) else "left")
    for row in cells:
        confirmed = row[4] if max(map(len, row[4].split("\n"))) <= widths[4] else _narrow_confirmed(row[4])
        table.add_row(_wrap(row[0], widths[0]), _wrap(row[1], widths[1], "_", ""), *row[2:4], confirmed,
                      _wrap_lines(row[5], widths[5]))
    return table


def _with_unit(cell: str, report: RunReport, shared: str | None) -> str:
    """A score cell of runs whose units differ (no title names one) with its own unit."""
    if not cell or shared is not None or not report.score_unit:
        return cell
    number, bracket, rest = cell.partition(" (")
    return f"{number} {report.score_unit}{bracket}{rest}"


def score_label(unit: str, what: str = "score") -> str:
    return f"{what} ({unit})" if unit else what


def integer_ticks(axes, y: bool = False) -> None:
    """Trials and experiments are counted: no tick at trial 2.5 (on the y axis too if `y`)."""
    from matplotlib.ticker import MaxNLocator

    for axis in (axes.xaxis, axes.yaxis) if y else (axes.xaxis,):
        axis.set_major_locator(MaxNLocator(integer=True))


def legend_below(figure, axes, ncols: int = 3, **options) -> None:
    """A legend outside the axes, under them, so it never covers data. Constrained layout makes
    room below for it but never narrows it, so it takes the most columns, up to `ncols`, whose
    width fits inside the figure (long labels stack one a row)."""
    handles, labels = axes.get_legend_handles_labels()
    if not handles:
        return
    renderer = _renderer(figure)
    for columns in range(min(ncols, len(handles)), 0, -1):
        legend = figure.legend(handles, labels, loc="outside lower center", ncols=columns, fontsize=8,
                               frameon=False, **options)
        if columns == 1 or legend.get_window_extent(renderer).width <= figure.bbox.width:
            return
        legend.remove()


def fit_titles(figure) -> None:
    """Break each axes title and the figure's title that is wider than the figure at spaces, so
    that none is cut off at the edges (matplotlib's `wrap=True` ignores constrained layout)."""
    import textwrap

    renderer = _renderer(figure)
    titles = [axes.title for axes in figure.axes]
    if getattr(figure, "_suptitle", None) is not None:  # the Text itself; get_suptitle gives only its string
        titles.append(figure._suptitle)
    for title in titles:
        text = title.get_text()
        width = title.get_window_extent(renderer).width
        if text and width > figure.bbox.width:
            columns = max(20, int(max(map(len, text.splitlines())) * 0.95 * figure.bbox.width / width))
            title.set_text("\n".join(textwrap.fill(line, columns, break_long_words=False, break_on_hyphens=False)
                                     for line in text.splitlines()))  # a path or a name stays whole


def _renderer(figure):
    """The figure's renderer, giving it the headless Agg canvas when it has none that draws."""
    if not hasattr(figure.canvas, "get_renderer"):
        from matplotlib.backends.backend_agg import FigureCanvasAgg

        FigureCanvasAgg(figure)
    return figure.canvas.get_renderer()


def learning_curve_png(report: RunReport) -> bytes:
    """Score per trial, best so far (an online run: the mean of its last trials) and the
    confirmation (mean ± std), as PNG bytes; headless."""
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib.figure import Figure

    figure = Figure(figsize=(6.4, 4.2), dpi=100, layout="constrained")
    axes = figure.subplots()
    axes.plot(report.trial_index, report.scores, "o", markersize=3, alpha=0.6, label="score per trial")
    if report.online:  # its best trial is one lucky step: how it does lately instead
        axes.plot(report.trial_index, report.moving_mean, "-", linewidth=2,
                  label=f"mean of the last {RECENT} trials")
    else:
        # it holds until a better trial: a step at that trial, never a slope between two
        axes.plot(report.trial_index, report.best_so_far, "-", linewidth=2, drawstyle="steps-post", label="best so far")
    c = report.confirm
    if c and c["n"]:
        x = (max(report.trial_index) + 1) if report.trial_index else 0
        axes.errorbar([x], [c["mean"]], yerr=[c["std"]], fmt="s", color="tab:red", capsize=5,
                      label=f"confirmation of trial {c['source_trial']}: mean ± std, n={c['n']}")
    axes.set_xlabel("trial (numbered from 0, as in the log)")
    axes.set_ylabel(score_label(report.score_unit))
    axes.set_title(f"{report.name} ({report.optimiser})")
    integer_ticks(axes)
    axes.grid(alpha=0.3)
    legend_below(figure, axes)
    buffer = io.BytesIO()
    figure.savefig(buffer, format="png")
    return buffer.getvalue()


def learning_curve(report: RunReport, path: Path) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_bytes(learning_curve_png(report))
    return path


def figure_stems(names: list[str], runs: list[str]) -> dict[str, str]:
    """A file-name stem per run, unique among them: its recipe name and the folders that tell
    it from the others (two runs of one recipe in results/a/seed-1 and results/b/seed-1 differ)."""
    short = short_names(runs)
    stems: dict[str, str] = {}
    for name, run in zip(names, runs):
        base = stem = _join_overlapping(name, short[run].replace("/", "-"))
        number = 1
        while stem in stems.values():  # "a-b/c" and "a/b-c"
            number += 1
            stem = f"{base}-{number}"
        stems[run] = stem
    return stems


def _join_overlapping(name: str, folders: str) -> str:
    """"millirobot-prior-robot2" + "prior-robot2-seed-1" -> "millirobot-prior-robot2-seed-1"."""
    head, tail = name.replace("_", "-").split("-"), folders.replace("_", "-").split("-")
    for size in range(min(len(head), len(tail)), 0, -1):
        if head[-size:] == tail[:size]:
            return "-".join([*head, *tail[size:]])
    return f"{name}-{folders}"
