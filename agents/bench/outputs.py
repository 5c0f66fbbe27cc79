"""Every output of a benchmark run: the files of ``--out`` and the page, listed before
the first run (:func:`planned`, for the command line's checks) and written after the last
(:func:`write_all`).
"""

from __future__ import annotations

import json
import shutil

from agents.bench import blocks, board as _board, plots, provenance as _prov, report
from agents.bench.runs import COLUMNS, RUN_COLUMNS, aggregate, run_variants, write_csv

#: the files of ``--out``
OUT_FILES = ("runs.csv", "leaderboard.csv", "controllers.csv", "leaderboard.md",
             "leaderboard.json", "provenance.json")
OUT_FIGURES = ("leaderboard.png", "critical_traces.png")


def planned(a) -> list[tuple]:
    """The outputs of a run with the settings ``a`` (``out``, ``variants``,
    ``update_page``, ``readme_top``): ``(flag, path, kind)`` triples for
    :func:`agents.cli.common.check_outputs`."""
    outs = [("--out", a.out, "dir")]
    outs += [("--out", a.out / f, "file") for f in OUT_FILES]
    outs += [("--out", a.out / f, "figure") for f in OUT_FIGURES]
    if a.variants:
        outs += [("--out", a.out / f, "file") for f in ("variants.csv", "variants.md")]
    if a.update_page is not None:
        outs += [("--update-page", a.update_page, "file"),
                 ("--update-page", blocks.meta_path(a.update_page), "file"),
                 ("--update-page", blocks.figure_path(a.update_page), "figure")]
    if a.readme_top is not None:
        outs.append(("--readme-top", a.readme_top, "file"))
    return outs


def write_all(a, results: list[dict], wall: float) -> dict:
    """Every output of a finished benchmark (``--out`` and the page); returns the board."""
    runs = [r["row"] for r in results]
    rows = aggregate(runs)
    board = _board.leaderboard(rows, a.scenarios, runs)
    out = a.out
    write_csv(out / "leaderboard.csv", rows, COLUMNS)
    write_csv(out / "runs.csv", runs, RUN_COLUMNS)  # task order (the log: completion order)
    write_csv(out / "controllers.csv", _board.controller_rows(board), _board.CONTROLLER_COLUMNS)
    md = report.markdown(board, a)
    if a.variants:
        md += "\n" + run_variants(out, a.episode_s)
    (out / "leaderboard.md").write_text(md)
    prov = _prov.provenance(a, wall_s=wall,
                            files={f for r in results for f in r.get("files", ())})
    (out / "provenance.json").write_text(json.dumps(prov, indent=1, sort_keys=True) + "\n")
    doc = {"provenance": prov, "controllers": _board.controller_rows(board), "cells": rows,
           "claims": report.claims(board)}
    if board.get("held2"):
        doc["held_out_2"] = {"groups": board["held2_groups"],
                             "rows": _board.held_out_2_rows(board)}
    (out / "leaderboard.json").write_text(json.dumps(_prov._json_clean(doc), indent=1,
                                                     default=_prov._json_default) + "\n")
    plots.plot_traces(results, [d["controller"] for d in board["ranking"]],
                      out / "critical_traces.png")
    plots.plot_intervals(board, out / "leaderboard.png")
    if a.update_page is not None:
        page = a.update_page
        fig = blocks.figure_path(page)
        body = blocks.page_body(md, _prov.command_line(a),
                                _prov.provenance_line(prov, blocks.meta_path(page).name),
                                fig.name)
        top = None
        if a.readme_top is not None:
            top = (a.readme_top, blocks.top_body(report.top_rows(board, blocks.TOP_ROWS),
                                                 page, a.readme_top, blocks.TOP_ROWS))
        shutil.copyfile(out / "leaderboard.png", fig)
        blocks.write_page(page, a.track, body, blocks.block_meta(prov, body), top)
        print(f"updated the leaderboard block of {page}, {blocks.meta_path(page)}, {fig}"
              + (f" and the top rows of {a.readme_top}" if top else ""))
    return board
