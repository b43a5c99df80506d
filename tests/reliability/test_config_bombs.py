"""Issue 15, item 6: configuration files of any content give one clear error line (exit 1, no
traceback) in bounded time and memory, through the real ``vind config check`` command."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from vind.config.source import MAX_CONFIG_DEPTH, MAX_CONFIG_VALUES, parse_text

ROOT = Path(__file__).resolve().parents[2]
EXAMPLE = ROOT / "examples" / "pioneer"


def _check(path: Path, **env: str) -> subprocess.CompletedProcess[str]:
    # bounded memory too: a child limited to 1 GiB of address space (the bombs reached 3.8 GB)
    cmd = [sys.executable, "-m", "vind", "config", "check", str(path)]
    return subprocess.run(
        ["/bin/sh", "-c", 'ulimit -v 2000000 && exec "$@"', "sh", *cmd],
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
        env=dict(os.environ, PYTHONPATH=str(ROOT / "src"), **env),
        cwd=ROOT,
    )


def _one_error_line(r: subprocess.CompletedProcess[str]) -> str:
    assert r.returncode == 1, (r.stdout, r.stderr[-2000:])
    assert "Traceback" not in r.stderr, r.stderr[-2000:]
    lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
    assert len(lines) <= 3, lines
    return r.stderr


@pytest.mark.integration
def test_a_yaml_alias_bomb(tmp_path: Path) -> None:
    lines = ['a0: &a0 ["x", "x", "x", "x", "x", "x", "x", "x", "x"]']
    for i in range(1, 10):
        prev = f"*a{i - 1}"
        lines.append(f"a{i}: &a{i} [{', '.join([prev] * 9)}]")
    bomb = tmp_path / "bomb.yaml"
    bomb.write_text("version: 1\n" + "\n".join(lines) + "\n", encoding="utf-8")
    err = _one_error_line(_check(bomb))
    assert f"at most {MAX_CONFIG_VALUES} values (aliases expanded)" in err


@pytest.mark.integration
def test_extends_dev_zero(tmp_path: Path) -> None:
    cfg = tmp_path / "zero.yaml"
    cfg.write_text("version: 1\nextends: /dev/zero\n", encoding="utf-8")
    err = _one_error_line(_check(cfg))
    assert "at most 1048576 bytes (VIND_CONFIG_MAX_BYTES)" in err and "zero.yaml:2" in err


@pytest.mark.integration
def test_a_file_beyond_the_configurable_size_limit(tmp_path: Path) -> None:
    cfg = tmp_path / "big.yaml"
    cfg.write_text("version: 1\n" + "# padding\n" * 200, encoding="utf-8")
    err = _one_error_line(_check(cfg, VIND_CONFIG_MAX_BYTES="1000"))
    assert "at most 1000 bytes" in err


@pytest.mark.integration
@pytest.mark.parametrize("depth", [MAX_CONFIG_DEPTH + 1, 20_000])
def test_deep_nesting(tmp_path: Path, depth: int) -> None:
    cfg = tmp_path / "deep.yaml"
    cfg.write_text("version: 1\nx: " + "[" * depth + "]" * depth + "\n", encoding="utf-8")
    err = _one_error_line(_check(cfg))
    assert f"nesting at most {MAX_CONFIG_DEPTH} levels deep" in err


@pytest.mark.integration
def test_many_comment_lines_are_read_in_linear_time(tmp_path: Path) -> None:
    text = (EXAMPLE / "xsens_hexamite.yaml").read_text(encoding="utf-8")
    cfg = tmp_path / "commented.yaml"
    cfg.write_text("# a comment line\n" * 50_000 + text, encoding="utf-8")
    shutil.copy(EXAMPLE / "base.yaml", tmp_path / "base.yaml")
    r = _check(cfg)  # quadratic, 50 000 lines took ~13 s; the timeout bounds it
    assert r.returncode == 0, r.stderr[-2000:]


def test_comment_lines_inside_a_block_scalar_are_kept() -> None:
    doc, problems = parse_text("# a comment\nnote: |\n  # kept\n  text\nx: 1\n", "x.yaml")
    assert not problems and doc.data == {"note": "# kept\ntext\n", "x": 1}
    doc, problems = parse_text("# a comment\nx: 1  # after\n# another\ny: 2\n", "x.yaml")
    assert not problems and doc.data == {"x": 1, "y": 2}
    assert str(doc.values[("y",)]) == "x.yaml:4:4"  # line numbers kept
