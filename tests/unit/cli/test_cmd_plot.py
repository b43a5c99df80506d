"""``vind plot``: figures from TUM files and replay folders; one-line errors with exit code 1."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

import vind.cli.main as main_module
from vind.geometry import quat_from_euler_zyx
from vind.interop.tum import write_tum

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def _track(n: int = 300, scale: float = 1.0, shift: float = 0.0) -> tuple[np.ndarray, ...]:
    k = np.arange(n)
    stamps = 1_700_000_000 * 10**9 + k * 50_000_000  # 20 Hz
    t = k * 0.02
    pos = scale * np.column_stack([4 * np.cos(t), 3 * np.sin(t), 0 * t]) + shift
    q = quat_from_euler_zyx(t + np.pi / 2, 0.0 * t, 0.0 * t)
    return stamps, pos, q


def _replay_folder(folder: Path, with_state: bool = True) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    for name, scale in (("ekf", 1.0), ("ukf", 1.02)):
        stamps, pos, q = _track(scale=scale, shift=0.5)
        write_tum(folder / f"{name}.tum", stamps, pos, q)
        if with_state and name == "ekf":
            rows = ["t_s,x,y,yaw,sigma_x,sigma_y,sigma_yaw"]
            rows += [f"{s * 1e-9:.9g},{p[0]},{p[1]},0,0.2,0.1,0.05" for s, p in
                     zip(stamps.tolist(), pos.tolist(), strict=True)]  # fmt: skip
            (folder / f"{name}_state.csv").write_text("\n".join(rows) + "\n", encoding="utf-8")
    (folder / "summary.txt").write_text("summary\n", encoding="utf-8")
    return folder


def _reference(path: Path) -> Path:
    write_tum(path, *_track())
    return path


def _is_png(path: Path) -> bool:
    return path.is_file() and path.read_bytes()[:8] == PNG_MAGIC and path.stat().st_size > 20_000


def test_plot_tum_files(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    ref = _reference(tmp_path / "ref.tum")
    stamps, pos, q = _track(shift=1.0)
    write_tum(tmp_path / "est.tum", stamps, pos, q)
    out = tmp_path / "fig.png"
    code = main_module.main(
        ["plot", str(tmp_path / "est.tum"), "--reference", str(ref), "-o", str(out)]
    )
    assert code == 0
    assert capsys.readouterr().out == f"wrote {out}\n"
    assert _is_png(out)
    # without a reference, nothing is aligned
    out2 = tmp_path / "raw.png"
    assert (
        main_module.main(["plot", str(tmp_path / "est.tum"), "-o", str(out2), "--title", "x"]) == 0
    )
    assert _is_png(out2)


def test_plot_replay_folder_with_errors_and_ellipses(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    run = _replay_folder(tmp_path / "run")
    ref = _reference(tmp_path / "ref.tum")
    out = tmp_path / "figs" / "all.png"
    out.parent.mkdir()
    errs = tmp_path / "figs" / "err.png"
    args = ["plot", str(run), "-r", str(ref), "--align", "se2", "-o", str(out)]
    args += ["--errors", str(errs), "--ellipses", "25"]
    assert main_module.main(args) == 0
    cov = tmp_path / "figs" / "all_ekf_cov.png"
    assert capsys.readouterr().out.splitlines() == [f"wrote {p}" for p in (out, errs, cov)]
    for p in (out, errs, cov):
        assert _is_png(p)
    assert not (tmp_path / "figs" / "all_ukf_cov.png").exists()  # no state CSV for ukf


def test_plot_pdf_output(tmp_path: Path) -> None:
    run = _replay_folder(tmp_path / "run", with_state=False)
    out = tmp_path / "fig.pdf"
    assert main_module.main(["plot", str(run), "-o", str(out)]) == 0
    assert out.read_bytes()[:5] == b"%PDF-"


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        (["--align", "se3"], "--align se3 needs a --reference"),
        (["--errors", "e.png"], "--errors needs a --reference"),
        (["--ellipses", "0"], "--ellipses: expected a number of samples ≥ 1, got 0"),
        (["--ellipses", "10"], "--ellipses: no <name>_state.csv beside any trajectory"),
    ],
)
def test_option_mistakes(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], extra: list[str], message: str
) -> None:
    run = _replay_folder(tmp_path / "run", with_state=False)
    assert main_module.main(["plot", str(run), "-o", str(tmp_path / "f.png"), *extra]) == 1
    err = capsys.readouterr().err
    assert err.startswith(f"vind: error: {message}") and err.count("\n") == 1
    assert not (tmp_path / "f.png").exists()  # checked before anything is drawn


@pytest.mark.parametrize(
    ("option", "value", "message"),
    [
        ("--dpi", "100000", "expected a number from 10 to 1200, got '100000'"),
        ("--dpi", "5", "expected a number from 10 to 1200, got '5'"),
        ("--dpi", "nan", "expected a finite number, got 'nan'"),
        ("--n-sigma", "-1", "expected a positive number, got '-1'"),
        ("--n-sigma", "0", "expected a positive number, got '0'"),
        ("--n-sigma", "nan", "expected a finite number, got 'nan'"),
        ("--n-sigma", "inf", "expected a finite number, got 'inf'"),
    ],
)
def test_option_values_out_of_range_are_usage_errors(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], option: str, value: str, message: str
) -> None:
    run = _replay_folder(tmp_path / "run")
    with pytest.raises(SystemExit) as exc:
        main_module.main(["plot", str(run), "-o", str(tmp_path / "f.png"), f"{option}={value}"])
    assert exc.value.code == 2
    assert f"{option}: {message}" in capsys.readouterr().err
    assert not (tmp_path / "f.png").exists()


def test_the_path_printed_is_the_file_written(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    ok = _reference(tmp_path / "ref.tum")
    # matplotlib appends .png to a name without a suffix: that is the file to name
    bare = tmp_path / "pnoext"
    assert main_module.main(["plot", str(ok), "-o", str(bare)]) == 0
    assert capsys.readouterr().out == f"wrote {bare}.png\n"
    assert _is_png(tmp_path / "pnoext.png") and not bare.exists()
    # a folder is not a figure file: refused before anything is drawn
    folder = tmp_path / "adir"
    folder.mkdir()
    assert main_module.main(["plot", str(ok), "-o", str(folder)]) == 1
    captured = capsys.readouterr()
    assert captured.err == (
        f"vind: error: --output {folder}: is a directory; expected a figure file "
        "(.png, .pdf, .svg)\n"
    )
    assert captured.out == "" and not (tmp_path / "adir.png").exists()


def test_missing_and_unreadable_files(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    missing = tmp_path / "nope.tum"
    assert main_module.main(["plot", str(missing), "-o", str(tmp_path / "f.png")]) == 1
    assert capsys.readouterr().err == f"vind: error: {missing}: no such file or directory\n"
    junk = tmp_path / "junk.tum"
    junk.write_bytes(b"\x00\xff\xfe\xfd")
    assert main_module.main(["plot", str(junk), "-o", str(tmp_path / "f.png")]) == 1
    assert capsys.readouterr().err.startswith(f"vind: error: {junk}: not a text file")
    ok = _reference(tmp_path / "ref.tum")
    assert main_module.main(["plot", str(ok), "-r", str(missing)]) == 1
    assert "no such file or directory" in capsys.readouterr().err
    out = tmp_path / "no" / "dir" / "f.png"
    assert main_module.main(["plot", str(ok), "-o", str(out)]) == 1
    assert capsys.readouterr().err.startswith(f"vind: error: {out}: cannot write the figure")


def test_ellipse_rows_must_match_the_poses(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    run = _replay_folder(tmp_path / "run")
    csv = run / "ekf_state.csv"
    csv.write_text("\n".join(csv.read_text(encoding="utf-8").splitlines()[:-5]) + "\n", "utf-8")
    code = main_module.main(["plot", str(run), "--ellipses", "5", "-o", str(tmp_path / "f.png")])
    assert code == 1
    assert "295 rows for the 300 poses" in capsys.readouterr().err
    assert not (tmp_path / "f.png").exists()


def test_without_matplotlib(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    ref = _reference(tmp_path / "ref.tum")
    monkeypatch.setitem(sys.modules, "matplotlib", None)
    assert main_module.main(["plot", str(ref), "-o", str(tmp_path / "f.png")]) == 1
    err = capsys.readouterr().err
    assert err.startswith("vind: error: plotting needs matplotlib: install vind[plot]")
    assert not (tmp_path / "f.png").exists()


def test_help_lists_plot(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as exc:
        main_module.main(["plot", "--help"])
    assert exc.value.code == 0
    out = capsys.readouterr().out
    for opt in ("--reference", "--align", "--output", "--title", "--errors", "--ellipses"):
        assert opt in out
