"""``vind keys`` and ``vind directory`` argument handling (the library calls behind them)."""

from __future__ import annotations

import stat
from pathlib import Path

import pytest

from vind.cli.main import main


def test_keys_generate_and_list(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    d = tmp_path / "keys"
    assert main(["keys", "generate", "ekf0", "--dir", str(d)]) == 0
    assert main(["keys", "generate", "cam", "--dir", str(d)]) == 0
    out = capsys.readouterr().out
    assert "ekf0.key_secret (secret, mode 0600)" in out
    assert stat.S_IMODE((d / "ekf0.key_secret").stat().st_mode) == 0o600
    assert main(["keys", "list", "--dir", str(d)]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert [line.split()[0] for line in lines] == ["cam", "ekf0"]
    assert all(line.split()[2] == "pair" for line in lines)
    (d / "cam.key_secret").chmod(0o644)
    (d / "ekf0.key_secret").unlink()
    main(["keys", "list", "--dir", str(d)])
    out = capsys.readouterr().out
    assert "SECRET READABLE BY OTHERS" in out and "public" in out


def test_keys_errors_are_one_line(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["keys", "generate", "a", "--dir", str(tmp_path)]) == 0
    assert main(["keys", "generate", "a", "--dir", str(tmp_path)]) == 1
    assert "vind: error: keys of 'a' exist already" in capsys.readouterr().err
    assert main(["keys", "list", "--dir", str(tmp_path / "nope")]) == 1
    assert "does not exist" in capsys.readouterr().err


def test_directory_bad_arguments(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["directory", "--ttl-s", "0"]) == 1
    assert "--ttl-s: expected a positive number" in capsys.readouterr().err
    assert main(["directory", "--endpoint", "tcp://256.1.1.1:1"]) == 1
    assert "cannot bind" in capsys.readouterr().err
