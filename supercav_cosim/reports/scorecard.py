"""Score cards (:mod:`..analysis.scoring`) as files: ``scorecard.json``, ``scorecard.md`` (a table per card, and the
success rates beside the shipped laws') and ``scorecard.png`` (the success rates with their intervals)."""
from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any, Mapping, Sequence

from ..analysis.scoring import CLASSES, CONDITIONS, SCORING_VERSION
from .figures import pyplot


def _m(value: float | None, scale: float = 1.0, digits: int = 2) -> str:
    return "-" if value is None else f"{value * scale:.{digits}f}"


def _rate(c: Mapping[str, Any]) -> str:
    if not c["cases"]:
        return "-"
    lo, hi = c["wilson"]
    return f"{c['successes']}/{c['cases']} = {c['success_rate']:.2f} [{lo:.2f}, {hi:.2f}]"


def card_table(document: Mapping[str, Any]) -> list[str]:
    """The markdown table of one card: a row per class and the overall row."""
    lines = ["| class | success (Wilson 95 %) | worst / median max\\|z - z_d\\| 12-20 s (cm) | median IAE z (m s) "
             "| median TV fin / cav (rad) | median time at \\|u\\| limit fin / cav (s) | median time at rate limit "
             "fin / cav (s) | diverged | failed to run |",
             "|---|---|---|---|---|---|---|---|---|"]
    rows = [(name, document["classes"][name]) for name in CLASSES if name in document["classes"]]
    for name, c in rows + [("**overall**", document["overall"])]:
        e = c["effort"]
        failed = ", ".join(f"{n} {o}" for o, n in c["failed"].items() if n) or "0"
        lines.append(
            f"| {name} | {_rate(c)} | {_m(c['worst_error'], 100)} / {_m(c['median_error'], 100)} "
            f"| {_m(c['median_iae'], 1, 3)} "
            f"| {_m(e['fin']['total_variation'])} / {_m(e['cavitator']['total_variation'])} "
            f"| {_m(e['fin']['time_at_magnitude_limit'], 1, 3)} "
            f"/ {_m(e['cavitator']['time_at_magnitude_limit'], 1, 3)} "
            f"| {_m(e['fin']['time_at_rate_limit'], 1, 3)} / {_m(e['cavitator']['time_at_rate_limit'], 1, 3)} "
            f"| {c['divergences']} | {failed} |")
    return lines


def comparison_table(cards: Mapping[str, Mapping[str, Any]]) -> list[str]:
    """Success rates per class, a column per card (``cards``: column title -> document)."""
    names = list(cards)
    lines = ["| class | " + " | ".join(names) + " |", "|---|" + "---|" * len(names)]
    for cls in [*CLASSES, "overall"]:
        cells = []
        for doc in cards.values():
            c = doc["overall"] if cls == "overall" else doc["classes"].get(cls)
            cells.append("-" if c is None or not c["cases"] else
                         f"{c['successes']}/{c['cases']} ({c['wilson'][0]:.2f}-{c['wilson'][1]:.2f})")
        lines.append(f"| {'**overall**' if cls == 'overall' else cls} | " + " | ".join(cells) + " |")
    return lines


def write_figure(path: Path, cards: Mapping[str, Mapping[str, Any]]) -> None:
    """Success rate per class and card, with the Wilson interval as an error bar."""
    plt = pyplot()
    classes = [*CLASSES, "overall"]
    fig, ax = plt.subplots(figsize=(9, 3.8))
    width = 0.8 / max(1, len(cards))
    for j, (title, doc) in enumerate(cards.items()):
        xs, ys, lo, hi = [], [], [], []
        for i, cls in enumerate(classes):
            c = doc["overall"] if cls == "overall" else doc["classes"].get(cls)
            if c and c["cases"]:
                xs.append(i - 0.4 + width * (j + 0.5))
                ys.append(c["success_rate"])
                lo.append(max(0.0, c["success_rate"] - c["wilson"][0]))
                hi.append(max(0.0, c["wilson"][1] - c["success_rate"]))
        ax.bar(xs, ys, width, yerr=[lo, hi], capsize=2, label=title)
    ax.set_xticks(range(len(classes)), [c.replace("_", "\n") for c in classes], fontsize=8)
    ax.set_ylim(0, 1.05)
    ax.set_ylabel("success rate (Wilson 95 %)")
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.0, 1.0))
    ax.set_title(f"Fault-tolerance benchmark, scoring version {SCORING_VERSION}", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def write_scorecard(out: Path, document: Mapping[str, Any], shipped: Mapping[str, Mapping[str, Any]],
                    header: Sequence[str] = ()) -> list[Path]:
    """``out/scorecard.json``, ``scorecard.md`` and ``scorecard.png`` of ``document``, beside the shipped laws'
    cards ``shipped`` (law -> document; those of another suite or version are left out, and said so)."""
    out.mkdir(parents=True, exist_ok=True)
    name = document["controller"]["name"]
    same = {law: d for law, d in shipped.items()
            if d.get("scoring_version") == SCORING_VERSION and d.get("suite") == document["suite"]}
    md = [f"# Score card: {name}", "", *header,
          f"Suite `{document['suite']}`, scoring version {SCORING_VERSION} (docs/BENCHMARK.md says what they are).",
          "", CONDITIONS, "", *card_table(document), ""]
    if same:
        md += ["## Beside the shipped laws", "", "Cases succeeded per class (Wilson 95 % interval); the shipped "
               "laws' cards are those of docs/BENCHMARK.md, run on the same suite.", "",
               *comparison_table({name: document, **same}), ""]
    elif shipped:
        md += ["The shipped laws' cards are of another suite or scoring version: not compared.", ""]
    md.append("![success rates](scorecard.png)")
    paths = [out / "scorecard.json", out / "scorecard.md", out / "scorecard.png"]
    _atomic(paths[0], json.dumps(document, indent=1) + "\n")
    _atomic(paths[1], "\n".join(md) + "\n")
    write_figure(paths[2], {name: document, **same})
    return paths


def _atomic(path: Path, text: str) -> None:
    partial = path.with_name(f".{path.name}.tmp")
    partial.write_text(text, encoding="utf-8")
    os.replace(partial, path)


def write_shipped(folder: Path, cards: Mapping[str, Mapping[str, Any]], suite: str) -> list[Path]:
    """``folder/scorecard.md`` and ``scorecard.png``: the shipped laws' cards side by side (cards.json holds
    them as data)."""
    folder.mkdir(parents=True, exist_ok=True)
    md = [f"# The shipped laws' score cards: suite `{suite}`", "",
          f"Scoring version {SCORING_VERSION} (docs/BENCHMARK.md); regenerated by `supercav-cosim score --shipped "
          f"--suite {suite}`; the data: scenarios/benchmark/{suite}/cards.json.", "", CONDITIONS, "",
          "Cases succeeded per class (Wilson 95 % interval):", "", *comparison_table(cards), ""]
    for law, document in cards.items():
        md += [f"## {law}", "", *card_table(document), ""]
    md.append("![success rates](scorecard.png)")
    _atomic(folder / "scorecard.md", "\n".join(md) + "\n")
    write_figure(folder / "scorecard.png", cards)
    return [folder / "scorecard.md", folder / "scorecard.png"]
