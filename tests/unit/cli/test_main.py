"""The `vind` entry point: help, version, error formatting, `python -m vind`."""

from __future__ import annotations

import argparse
import subprocess
import sys

import pytest

import vind.cli.main as main_module
from vind import __version__
from vind.errors import ConfigError, TransportError


def test_help_lists_subcommands(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as exc:
        main_module.main(["--help"])
    assert exc.value.code == 0
    out = capsys.readouterr().out
    assert "usage: vind" in out and "replay" in out


def test_no_command_is_a_usage_error(capsys: pytest.CaptureFixture[str]) -> None:
    assert main_module.main([]) == 2
    captured = capsys.readouterr()
    assert captured.out == "" and "usage: vind" in captured.err


def test_version(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as exc:
        main_module.main(["--version"])
    assert exc.value.code == 0
    assert capsys.readouterr().out.strip() == f"vind {__version__}"


def _parser_with(handler: object) -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="vind")
    sub = parser.add_subparsers()
    p = sub.add_parser("boom")
    p.set_defaults(func=handler)
    parser.add_argument("-v", "--verbose", action="count", default=0)
    return parser


def test_vind_error_is_one_line_and_exit_1(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    def handler(_: argparse.Namespace) -> int:
        raise TransportError("cannot bind tcp://127.0.0.1:1: permission denied")

    monkeypatch.setattr(main_module, "build_parser", lambda: _parser_with(handler))
    assert main_module.main(["boom"]) == 1
    err = capsys.readouterr().err
    assert err == "vind: error: cannot bind tcp://127.0.0.1:1: permission denied\n"


def test_config_error_prints_every_problem(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    def handler(_: argparse.Namespace) -> int:
        raise ConfigError("2 problems", ["a.yaml:1:1: x: bad", "a.yaml:2:3: y: bad"])

    monkeypatch.setattr(main_module, "build_parser", lambda: _parser_with(handler))
    assert main_module.main(["boom"]) == 1
    lines = capsys.readouterr().err.splitlines()
    assert lines == [
        "vind: error: a.yaml:1:1: x: bad",
        "vind: error: a.yaml:2:3: y: bad",
        "vind: 2 problems found",
    ]


def test_other_exceptions_are_bugs_with_traceback(monkeypatch: pytest.MonkeyPatch) -> None:
    def handler(_: argparse.Namespace) -> int:
        raise RuntimeError("a bug")

    monkeypatch.setattr(main_module, "build_parser", lambda: _parser_with(handler))
    with pytest.raises(RuntimeError, match="a bug"):
        main_module.main(["boom"])


def test_python_dash_m_vind_works() -> None:
    proc = subprocess.run(
        [sys.executable, "-m", "vind", "--version"], capture_output=True, text=True, check=False
    )
    assert proc.returncode == 0
    assert proc.stdout.strip() == f"vind {__version__}"


def test_an_unknown_option_shows_the_commands_own_usage(
    capsys: pytest.CaptureFixture[str],
) -> None:
    with pytest.raises(SystemExit) as exc:
        main_module.main(["config", "check", "--nope", "x.yaml"])
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert err.startswith("usage: vind config check")
    assert "vind config check: error: unrecognized arguments: --nope" in err
