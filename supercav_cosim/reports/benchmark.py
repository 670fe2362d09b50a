"""The fault-tolerance benchmark run (``python -m supercav_cosim.score``; docs/BENCHMARK.md): a controller FMU put
in the loop through its map, each fault class of a suite run as a campaign with it, its score card written beside
the shipped laws'; and the shipped laws' own cards."""
from __future__ import annotations

import csv
import json
import sys
from dataclasses import replace
from pathlib import Path
from typing import Any, Mapping

from ..analysis.scoring import CONDITIONS, SUITES, scorecard, suite_campaigns
from ..campaigns.runner import run_campaign
from ..campaigns.schema import Campaign, load_campaign, toml_literal, with_submission
from ..loop.foreign import CONTROLLER, MAP_KEY
from ..loop.scenario import ScenarioError, load_scenario
from ..loop.toml_tables import flatten, read_toml
from .scorecard import comparison_table, write_scorecard, write_shipped

#: the shipped laws the benchmark scores
SHIPPED_LAWS = ("ftc", "backstepping", "ftc_constrained", "ftc_active")
CARDS_FILE = "cards.json"


def submission(fmu: str, map_file: str | None) -> list[str]:
    """The ``--set`` overrides that put ``fmu`` in the loop with the map and parameters of ``map_file``.

    Raises
    ------
    ScenarioError
        No such FMU; a map file that is not TOML or holds other tables.
    """
    path = Path(fmu).resolve()
    if not path.is_file():
        raise ScenarioError(fmu, "FMU", fmu, "no such file")
    sets = [f"fmus.{CONTROLLER}={json.dumps(str(path))}"]
    mapping: dict[str, Any] = {}
    parameters: dict[str, Any] = {}
    if map_file:
        raw = read_toml(Path(map_file), map_file, ScenarioError)[1]
        for key in raw:
            if key not in ("fmus", CONTROLLER):
                raise ScenarioError(map_file, key, raw[key], f"unknown table (expected [fmus.{MAP_KEY}.{CONTROLLER}] "
                                    f"and [{CONTROLLER}])")
        fmus = raw.get("fmus", {})
        if not isinstance(fmus, dict) or set(fmus) - {MAP_KEY} or not isinstance(fmus.get(MAP_KEY, {}), dict) \
                or set(fmus.get(MAP_KEY, {})) - {CONTROLLER}:
            raise ScenarioError(map_file, "fmus", fmus, f"expected only [fmus.{MAP_KEY}.{CONTROLLER}]")
        mapping = fmus.get(MAP_KEY, {}).get(CONTROLLER, {})
        if not isinstance(mapping, dict):
            raise ScenarioError(map_file, f"fmus.{MAP_KEY}.{CONTROLLER}", mapping, "expected a table")
        parameters = flatten(raw.get(CONTROLLER, {}))
    # an empty map still marks the controller as foreign (its variables of our names are taken)
    table = ", ".join(f"{k} = {toml_literal(v)}" for k, v in mapping.items())
    sets.append(f"fmus.{MAP_KEY}.{CONTROLLER}={{ {table} }}")
    sets += [f"{CONTROLLER}.{k}={toml_literal(v)}" for k, v in parameters.items()]
    return sets


def _class_campaign(path: Path, suite: str) -> Campaign:
    """A class's campaign, recorded (campaign.json) by its place in the suites, not by the absolute path of the
    installed file."""
    campaign = load_campaign(path)
    return replace(campaign, source=f"scenarios/benchmark/{suite}/{path.name}")


def _rows(out: Path) -> list[dict[str, str]]:
    with open(out / "cases.csv", newline="", encoding="utf-8") as f:
        return list(csv.DictReader(f))


def shipped_cards(folder: Path) -> dict[str, dict]:
    """The shipped laws' cards of the suite in ``folder`` (law -> card), as ``--shipped`` last wrote them; {} when
    none."""
    path = folder / CARDS_FILE
    return json.loads(path.read_text(encoding="utf-8")) if path.is_file() else {}


def score_fmu(fmu: str, map_file: str | None, suite: str, out: Path, workers: int | None,
              time_limit: float | None = None, quiet: bool = True, campaigns: Mapping[str, Path] | None = None) -> dict:
    """Run the suite with ``fmu`` in the loop and write its score card into ``out``; return the card.
    ``campaigns`` (class -> campaign file) stands for the suite's (a test's small one)."""
    sets = submission(fmu, map_file)
    campaigns = campaigns or suite_campaigns(suite)
    first = load_campaign(next(iter(campaigns.values())))
    foreign = load_scenario(first.scenario, sets, source=first.scenario_source).foreign  # checked before any run
    rows = {}
    for name, path in campaigns.items():
        campaign = with_submission(_class_campaign(path, suite), tuple(sets), foreign.model_name, time_limit)
        run_campaign(campaign, out / name, workers, engine="cosim", quiet=quiet)
        rows[name] = _rows(out / name)
        if not quiet:
            print(f"{name}: {sum(r['success'] == 'true' for r in rows[name])}/{len(rows[name])} succeeded",
                  file=sys.stderr)
    controller = {"name": foreign.model_name, "fmu": Path(fmu).name, "fmi_version": foreign.fmi_version,
                  "map": dict(foreign.mapping)}
    document = scorecard(rows, foreign.model_name, suite, controller)
    write_scorecard(out, document, shipped_cards(next(iter(campaigns.values())).parent))
    return document


def score_shipped(suite: str, out: Path, workers: int | None, docs: Path, quiet: bool = True,
                  campaigns: Mapping[str, Path] | None = None) -> dict[str, dict]:
    """Run the suite with the shipped laws and write their cards (``scenarios/benchmark/<suite>/cards.json``,
    ``docs/benchmark/<suite>/`` and the cards' block of ``docs/BENCHMARK.md``); return them."""
    campaigns = campaigns or suite_campaigns(suite)
    rows = {}
    for name, path in campaigns.items():
        run_campaign(_class_campaign(path, suite), out / name, workers, engine="monolithic", quiet=quiet)
        rows[name] = _rows(out / name)
    cards = {law: scorecard(rows, law, suite, {"name": law, "fmu": None, "fmi_version": None, "map": None})
             for law in SHIPPED_LAWS}
    folder = next(iter(campaigns.values())).parent
    (folder / CARDS_FILE).write_text(json.dumps(cards, indent=1) + "\n", encoding="utf-8")
    write_shipped(docs / "benchmark" / suite, cards, suite)
    _cards_block(docs / "BENCHMARK.md", {s_: shipped_cards(suite_campaigns(s_)["nominal"].parent) or None
                                         for s_ in SUITES} | {suite: cards})
    return cards


#: the lines of docs/BENCHMARK.md between which ``score --shipped`` writes the shipped laws' cards
BLOCK_BEGIN, BLOCK_END = "<!-- cards: the block below is written by `score --shipped` -->", "<!-- cards:end -->"


def _cards_block(doc: Path, by_suite: Mapping[str, Mapping[str, dict] | None]) -> None:
    """Rewrite the block of ``doc`` (when it has one) with each suite's comparison table."""
    if not doc.is_file():
        return
    text = doc.read_text(encoding="utf-8")
    if BLOCK_BEGIN not in text or BLOCK_END not in text:
        return
    lines = []
    for suite, cards in by_suite.items():
        if cards:
            n = next(iter(cards.values()))["overall"]["cases"]
            lines += [f"Suite `{suite}` ({n} cases; docs/benchmark/{suite}/scorecard.md has each law's whole card), "
                      "cases succeeded per class (Wilson 95 % interval). " + CONDITIONS, "",
                      *comparison_table(cards), "",
                      f"![{suite}](benchmark/{suite}/scorecard.png)", ""]
    head, rest = text.split(BLOCK_BEGIN, 1)
    tail = rest.split(BLOCK_END, 1)[1]
    doc.write_text(head + BLOCK_BEGIN + "\n" + "\n".join(lines) + BLOCK_END + tail, encoding="utf-8")
