"""``companion bench campaign``: the throughput of one fixed small campaign on 1 and on 2
local worker processes (figures, not a test; the machine's other load shows in them)."""

from __future__ import annotations

import io
import statistics
import tempfile
import time
from pathlib import Path

BENCH_CAMPAIGN = """\
name: bench
description: the fixed campaign of companion bench campaign
vehicle: f450
seed: 7
runs: {draws}
references: [figure8]
sim:
  duration_s: {duration}
  drag: 0.3
dispersions:
  mass_scale: {{uniform: [0.9, 1.1]}}
  wind_speed_m_s: {{uniform: [0, 3]}}
  wind_direction_deg: {{uniform: [0, 360]}}
controllers: [paper, lee-kf]
"""


def _throughput(path: Path, out: Path, workers: int) -> float:
    from companion.campaign.run import CampaignOptions, run_campaign

    start = time.perf_counter()
    result = run_campaign(path, CampaignOptions(out=out, workers=workers, fresh=True,
                                                plots=False, stream=io.StringIO()))
    elapsed = time.perf_counter() - start
    return result.flown / elapsed


def bench_campaign(draws: int = 12, duration_s: float = 10.0, repeat: int = 3) -> dict:
    """Median runs/s of the bench campaign (``draws`` draws x 2 controllers, ``duration_s``
    simulated seconds each) on 1 and on 2 workers, over ``repeat`` alternating measurements,
    and their ratio. The time is the whole campaign: planning, the worker processes' start,
    the flights, the journal and the table."""
    with tempfile.TemporaryDirectory(prefix="companion-bench-campaign-") as tmp:
        folder = Path(tmp)
        path = folder / "bench.yaml"
        path.write_text(BENCH_CAMPAIGN.format(draws=draws, duration=duration_s),
                        encoding="utf-8")
        one, two = [], []
        for _ in range(repeat):
            one.append(_throughput(path, folder / "one", 1))
            two.append(_throughput(path, folder / "two", 2))
    r1, r2 = statistics.median(one), statistics.median(two)
    return {"runs": 2 * draws, "sim_seconds_per_run": duration_s,
            "runs_per_s_1_worker": r1, "runs_per_s_2_workers": r2, "speedup_2_workers": r2 / r1}
