"""vind replay --rate: the recording through the transport into live filter nodes gives the
same trajectory as the direct replay."""

from __future__ import annotations

import numpy as np
import pytest

from vind.apps.demo import config_dir, to_recording
from vind.apps.paced import replay_paced
from vind.apps.replay import replay
from vind.config import load_config
from vind.errors import ConfigError
from vind.sim.recording import simulate
from vind.sim.scenarios import pioneer_paper_scenario


@pytest.mark.integration
def test_paced_replay_matches_direct_replay() -> None:
    cfg = load_config(config_dir() / "xsens_hexamite.yaml")
    rec = to_recording(simulate(pioneer_paper_scenario(6.0), seed=2))
    direct = replay(cfg, rec).tracks["ekf"]
    paced = replay_paced(cfg, rec, rate=4.0).tracks["ekf"]
    assert all(s["late"] == 0 for s in paced.stats.values())
    assert paced.stats["hexamite"]["applied"] == direct.stats["hexamite"]["applied"]
    # how many estimates the output timer emits depends on the machine's load (a late timer
    # skips what it missed), so only their values are compared
    assert len(paced.stamps_ns) > 10
    # at the paced estimates' stamps the two agree (typically to 0.01 mm; up to a few cm right
    # after a Hexamite update, which the interpolation of the 50 Hz direct track smooths over)
    x = np.interp(paced.stamps_ns, direct.stamps_ns, direct.position_m[:, 0])
    y = np.interp(paced.stamps_ns, direct.stamps_ns, direct.position_m[:, 1])
    late = paced.stamps_ns > paced.stamps_ns[0] + 1_000_000_000
    err = np.hypot(paced.position_m[late, 0] - x[late], paced.position_m[late, 1] - y[late])
    assert np.median(err) < 1e-3
    assert np.max(err) < 0.05


def test_rate_must_be_positive() -> None:
    cfg = load_config(config_dir() / "xsens_hexamite.yaml")
    rec = to_recording(simulate(pioneer_paper_scenario(2.0), seed=2))
    with pytest.raises(ConfigError, match="--rate: expected a positive factor, got 0"):
        replay_paced(cfg, rec, rate=0.0)
