"""vind.apps.demo: its configurations and the simulated run as a replayable recording."""

from __future__ import annotations

from vind.apps.demo import COMBINATIONS, config_dir, to_recording
from vind.config import load_config
from vind.msg import MessageKind
from vind.sim import pioneer_paper_scenario, simulate


def test_every_combination_has_a_valid_configuration() -> None:
    folder = config_dir()
    for stem, _imu, _aiding in COMBINATIONS:
        config = load_config(folder / f"{stem}.yaml")
        assert config.filter_names


def test_a_simulated_run_becomes_one_stream_per_sensor_and_kind() -> None:
    sim = simulate(pioneer_paper_scenario(duration_s=12.0), seed=1)
    rec = to_recording(sim)
    assert rec.source == f"vind.sim:{sim.scenario}(seed=1)"
    part = {
        MessageKind.TWIST3D: "gyro",
        MessageKind.ACCEL3D: "accel",
        MessageKind.POSE2D: "pose",
        MessageKind.POSE3D: "pose",
        MessageKind.TWIST2D: "twist",
        MessageKind.ACCEL2D: "accel",
    }
    expected: dict[str, tuple[MessageKind, int]] = {}
    for name, messages in sim.streams.items():
        for kind in {m.kind for m in messages}:
            count = sum(m.kind is kind for m in messages)
            expected[f"{name}#{part[kind]}"] = (kind, count)
    assert {k: (b.kind, len(b)) for k, b in rec.streams.items()} == expected
    # the IMUs split into their gyro and accelerometer streams
    assert any(k.endswith("#gyro") for k in rec.streams)
    assert any(k.endswith("#accel") for k in rec.streams)
