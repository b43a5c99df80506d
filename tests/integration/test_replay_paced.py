"""vind replay --rate: the recording through the transport into live filter nodes gives the
same trajectory as the direct replay."""

from __future__ import annotations

import numpy as np
import pytest

from vind.apps.demo import config_dir, to_recording
from vind.apps.paced import replay_paced
from vind.apps.replay import bind_streams, replay
from vind.config import load_config
from vind.errors import ConfigError
from vind.fusion.plan import build_fusion
from vind.sim.recording import simulate
from vind.sim.scenarios import pioneer_paper_scenario


@pytest.mark.integration
def test_paced_replay_matches_direct_replay() -> None:
    cfg = load_config(config_dir() / "xsens_hexamite.yaml")
    rec = to_recording(simulate(pioneer_paper_scenario(6.0), seed=2))
    direct = replay(cfg, rec).tracks["ekf"]
    # at 1x a stall of the filter thread of up to the lag window (0.5 s) delays but loses
    # nothing; faster, a loaded machine (a cold compile on the other test worker) makes
    # messages late
    paced = replay_paced(cfg, rec, rate=1.0).tracks["ekf"]
    assert all(s["late"] == 0 for s in paced.stats.values())
    assert paced.stats["hexamite"]["applied"] == direct.stats["hexamite"]["applied"]
    # how many estimates the output timer emits depends on the machine's load (a late timer
    # skips what it missed), so only their values are compared
    assert len(paced.stamps_ns) > 10
    # the reference: a core fed every message stamped up to each estimate's stamp, predicted
    # to it; a paced estimate equals it unless a message was still in flight when it was
    # computed (a few cm, right after a Hexamite update)
    plan = build_fusion(cfg, "ekf")
    core = plan.core
    events = sorted(
        (int(b.stamps_ns[i]) + core.time_offset_ns(name), core.stream_index(name), name, i, b)
        for name, b in bind_streams(plan, cfg, rec)
        for i in range(len(b))
    )
    k = 0
    err = []
    for t, x_paced in zip(paced.stamps_ns.tolist(), paced.states, strict=True):
        while k < len(events) and events[k][0] <= t:
            _, _, name, i, batch = events[k]
            core.push(name, batch.message(i))
            k += 1
        x_ref = core.belief_at(t).x
        err.append(float(np.hypot(x_paced[0] - x_ref[0], x_paced[1] - x_ref[1])))
    late = paced.stamps_ns > paced.stamps_ns[0] + 1_000_000_000
    err_late = np.array(err)[late]
    assert np.mean(err_late < 1e-9) > 0.5  # most estimates bit for bit (to the nm)
    assert np.max(err_late) < 0.1


def test_rate_must_be_positive() -> None:
    cfg = load_config(config_dir() / "xsens_hexamite.yaml")
    rec = to_recording(simulate(pioneer_paper_scenario(2.0), seed=2))
    with pytest.raises(ConfigError, match="--rate: expected a positive factor, got 0"):
        replay_paced(cfg, rec, rate=0.0)
