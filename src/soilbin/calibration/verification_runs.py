"""Verification runs: repeats at the calibrated parameters with new seeds.

As in the reference study (10 runs with Table 6), each test is run ``repeats`` times at
its calibrated parameters, each with its own seed (derived from the run key, which holds
a hash of the parameters, so new parameters give new runs and old ones are kept aside).
Statistics over the finished runs:

    mean = (1/n) sum y_i          SD = sqrt(sum (y_i - mean)^2 / (n - 1))
    error_percent = 100 |mean - target| / target
"""

from __future__ import annotations

import hashlib
import json
import math

from soilbin.calibration.spec import CampaignSpec, VirtualTestSpec, response_key, run_config_base
from soilbin.calibration.store import CampaignStore, derive_seed, run_key


def parameters_label(parameters: dict[str, float]) -> str:
    """``v`` + 10 hex digits of the parameters' hash (rounded to 1e-9)."""
    text = json.dumps({k: round(float(v), 9) for k, v in sorted(parameters.items())})
    return "v" + hashlib.sha256(text.encode()).hexdigest()[:10]


def verification_rows(campaign: CampaignSpec, test: VirtualTestSpec, *,
                      parameters: dict[str, float], repeats: int) -> list[dict]:
    """The store rows of the verification runs of one test."""
    label = parameters_label(parameters)
    base = run_config_base(campaign, test)
    rows = []
    for rep in range(int(repeats)):
        key = run_key(phase="verification", test_id=test.key, point=label, repeat=rep,
                      attempt=0)
        seed = derive_seed(campaign.seed, key) if campaign.deterministic else _fresh_seed()
        config = {**base, "run_key": key, "attempt": 0, "seed": seed, "point": -1,
                  "repeat": rep, "phase": "verification", "parameters": dict(parameters),
                  "response_key": response_key(test)}
        rows.append({"run_key": key, "phase": "verification", "test_id": test.key,
                     "point": -1, "repeat": rep, "attempt": 0, "point_type": "verification",
                     "coded": None, "parameters": dict(parameters), "seed": seed,
                     "config": config})
    return rows


def _repeats_all_failed(rows: list[dict]) -> int:
    """The repeats among ``rows`` (attempts of one test's runs) that only failed."""
    statuses: dict[int, set[str]] = {}
    for r in rows:
        statuses.setdefault(int(r["repeat"]), set()).add(r["status"])
    return sum(1 for s in statuses.values() if s == {"failed"})


def _fresh_seed() -> int:
    import secrets
    return secrets.randbelow(2**31)


def verification_stats(store: CampaignStore, test_id: str, *, parameters: dict[str, float],
                       target_deg: float, repeats: int) -> dict:
    """Mean, SD and error against the target of the finished verification runs.

    Only repeats ``0 .. repeats - 1`` count: a campaign resumed with fewer
    ``verification_repeats`` keeps the extra stored runs but leaves them out.

    Returns
    -------
    dict
        ``mean_deg``, ``sd_deg`` (None below 2 runs), ``target_deg``, ``error_percent``,
        ``count`` (repeats with a finished run), ``failed`` (repeats whose every attempt
        failed: none finished and none still to run; a failed attempt whose retry
        finished is not counted), ``angles_deg``, ``parameters``, ``runs`` (keys).
    """
    label = parameters_label(parameters)
    rows = [r for r in store.runs(phase="verification", test_id=test_id)
            if r["run_key"].split("/")[2] == label and int(r["repeat"]) < int(repeats)]
    done = [r for r in rows if r["status"] == "done"]
    angles = [float(r["response"]) for r in sorted(done, key=lambda r: r["repeat"])]
    n = len(angles)
    mean = sum(angles) / n if n else None
    sd = math.sqrt(sum((a - mean) ** 2 for a in angles) / (n - 1)) if n > 1 else None
    error = 100.0 * abs(mean - target_deg) / abs(target_deg) if n else None
    return {"mean_deg": mean, "sd_deg": sd, "target_deg": float(target_deg),
            "error_percent": error, "count": n,
            "failed": _repeats_all_failed(rows),
            "angles_deg": angles, "parameters": dict(parameters),
            "runs": [r["run_key"] for r in done]}
