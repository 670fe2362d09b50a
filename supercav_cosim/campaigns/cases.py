"""A campaign's cases: the values each sets (the grid's products, the random draws, the sweep) and the
``run --set`` overrides that apply them."""
from __future__ import annotations

import hashlib
import itertools
import json
import random
from typing import Any, Mapping

from .schema import Campaign, toml_literal


def overrides(campaign: Campaign, values: Mapping[str, Any]) -> list[str]:
    """The ``run --set`` assignments of a case: the campaign's submission (a controller FMU in the loop), then the
    case's values."""
    sets = [*campaign.submission, *(f"{k}={toml_literal(v)}" for k, v in values.items())]
    if campaign.windows():
        sets.append(f"metrics.windows={json.dumps(campaign.windows())}")
    return sets


def cases(campaign: Campaign) -> list[dict[str, Any]]:
    """Every case's values: the grid's product, per grid point ``samples`` draws from the seed; then the
    sweep's cases, one key at one value each."""
    rng = random.Random(campaign.seed)
    out = []
    points = [(list(g), point) for g in (campaign.grid, *campaign.also)
              for point in itertools.product(*(g[k] for k in g))]
    for keys, point in points:
        for _ in range(campaign.samples if campaign.distributions else 1):
            values = dict(zip(keys, point))
            for key, (kind, args) in campaign.distributions.items():
                if kind == "uniform":
                    values[key] = rng.uniform(args[0], args[1])
                elif kind == "normal":
                    values[key] = rng.gauss(args[0], args[1])
                elif kind == "integers":
                    values[key] = rng.randint(args[0], args[1])
                else:
                    values[key] = args[rng.randrange(len(args))]
            out.append(values)
    out += [{**campaign.sweep_with, key: v} for key, values in campaign.sweep.items() for v in values]
    return out


def case_id(values: Mapping[str, Any]) -> str:
    """A stable name for a case: a hash of its values."""
    return hashlib.sha256(json.dumps(values, sort_keys=True).encode()).hexdigest()[:12]
