"""companion campaign --scheduler: the same campaign on a Dask cluster (a LocalCluster here,
in this process, its scheduler reached over TCP as a remote one would be) gives the figures
of local worker processes, and a scheduler that does not answer is a clean error."""

from __future__ import annotations

import io

import pytest

from companion.campaign.run import CampaignOptions, run_campaign
from companion.campaign.store import Journal

CAMPAIGN = """\
name: dask
seed: 5
runs: 2
references: [circle]
sim: {duration_s: 2.5}
dispersions:
  mass_scale: {uniform: [0.9, 1.1]}
sweep:
  initial_attitude_error_deg: [0, 170]
controllers: [paper, lee-kf]
"""


def _rows(out):
    rows = sorted(Journal(out / "runs.jsonl").read(), key=lambda r: r["key"])
    return [{k: v for k, v in r.items() if k not in ("run", "wall_time_s", "flight_wall_s")}
            for r in rows]


def test_a_campaign_on_a_dask_cluster_flies_what_local_workers_fly(tmp_path):
    distributed = pytest.importorskip("distributed")  # the test extra installs it
    path = tmp_path / "c.yaml"
    path.write_text(CAMPAIGN.replace("sim: {duration_s: 2.5}",
                                     "sim: {duration_s: 2.5, thrust_law: lee}"))
    local = run_campaign(path, CampaignOptions(out=tmp_path / "local", workers=1, plots=False,
                                               stream=io.StringIO()))
    with distributed.LocalCluster(n_workers=1, threads_per_worker=2, processes=False,
                                  protocol="tcp", dashboard_address=None) as cluster:
        stream = io.StringIO()
        remote = run_campaign(path, CampaignOptions(out=tmp_path / "dask", plots=False,
                                                    scheduler=cluster.scheduler_address,
                                                    stream=stream))
        again = run_campaign(path, CampaignOptions(out=tmp_path / "dask", plots=False,
                                                   scheduler=cluster.scheduler_address,
                                                   stream=io.StringIO()))
    assert "on the Dask cluster at tcp://" in stream.getvalue()
    assert local.flown == remote.flown == 8 and again.flown == 0
    assert _rows(tmp_path / "local") == _rows(tmp_path / "dask")
    assert remote.summary["failed"] == local.summary["failed"] >= 2  # the 170 degree runs


def test_an_unreachable_scheduler_is_a_clean_error(tmp_path):
    pytest.importorskip("distributed")
    from companion.campaign.execute import run_dask
    from companion.campaign.plan import build_plan
    from companion.campaign.spec import read_campaign

    path = tmp_path / "c.yaml"
    path.write_text(CAMPAIGN)
    rows = []
    with pytest.raises(ValueError, match="cannot reach the Dask scheduler at tcp://127.0.0.1:9"):
        run_dask(build_plan(read_campaign(path)), rows.append, "tcp://127.0.0.1:9",
                 timeout_s=1.0)
    assert rows == []
