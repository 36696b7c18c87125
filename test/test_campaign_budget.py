"""Campaigns that cannot fit say so before they start."""

import pytest

from marine_adaptive_control.campaigns import campaign_cluster
from marine_adaptive_control.cli import campaign

pytestmark = pytest.mark.offline


def _main(capsys, *args):
    code = campaign.main(["--example", "rov_speed", "--seed", "0", *args])
    return code, capsys.readouterr()


def test_a_campaign_longer_than_an_hour_is_refused_with_its_estimate(tmp_path, capsys):
    out = tmp_path / "c"
    code, cap = _main(capsys, "--runs", "100000", "--duration", "100000", "--workers", "2", "--out", str(out))
    assert code == 2
    assert "would take longer than 1 h" in cap.err and "100,000 runs x 1,000,001 samples" in cap.err
    assert "--force" in cap.err
    assert not out.exists()                  # nothing started, no folder made


def test_a_sensor_campaign_whose_error_arrays_cannot_fit_in_memory_is_refused(tmp_path, capsys):
    """A batch of 200 runs x 1e8 samples: its two error arrays over the second half take 160 GB."""
    out = tmp_path / "c"
    code, cap = _main(capsys, "--runs", "200", "--duration", "1e7", "--sensors", "typical", "--workers", "1",
                      "--out", str(out))
    assert code == 2
    assert "does not fit in memory" in cap.err and "GiB per worker" in cap.err
    assert not out.exists()


def test_the_estimate_of_a_small_campaign_fits():
    args = campaign.build_parser().parse_args(["--example", "rov_speed", "--runs", "10", "--duration", "30",
                                               "--out", "unused", "--workers", "2"])
    definition, base, _ = campaign_cluster.resolve(args)
    est = campaign_cluster.estimate(args, definition, base)
    assert est["samples_per_run"] == 301 and est["workers"] == 2
    assert est["time_s"] == pytest.approx(10 * 301 * campaign_cluster.BATCH_SAMPLE_S / 2)
    assert campaign_cluster.budget_problem(args, est) is None
