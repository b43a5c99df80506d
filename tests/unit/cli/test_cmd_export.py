"""``vind export mat|kitti`` as a user runs them, around their outputs: an existing output
refused unless ``--force``, an input refused always, a folder where a file is needed named;
each a line ``vind: error: ...`` with exit code 1 and nothing written."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from vind.cli.main import main
from vind.geometry import quat_from_euler_zyx
from vind.interop import write_tum

FORCE = "exists; remove it, name another output or give --force to overwrite it"


def replay_folder(folder: Path, *filters: str) -> Path:
    """A ``vind replay`` output: ``<filter>.tum`` and ``<filter>_state.csv`` per filter."""
    folder.mkdir()
    stamps = 1_000_000_000 + np.arange(5) * 50_000_000
    q = np.stack([quat_from_euler_zyx(0.3 * k, 0.1, -0.2) for k in range(5)])
    for name in filters:
        write_tum(folder / f"{name}.tum", stamps, np.arange(15.0).reshape(5, 3), q)
        rows = "\n".join(f"{s * 1e-9:.9f},{k},{2 * k}" for k, s in enumerate(stamps))
        (folder / f"{name}_state.csv").write_text(f"t_s,x,y\n{rows}\n", encoding="utf-8")
    return folder


def export(capsys: pytest.CaptureFixture[str], *argv: str | Path) -> tuple[int, str, str]:
    code = main(["export", *map(str, argv)])
    out, err = capsys.readouterr()
    return code, out, err


def test_mat_refuses_an_existing_output_unless_force(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    lab = replay_folder(tmp_path / "lab", "ekf")
    out = tmp_path / "lab.mat"
    out.write_bytes(b"kept")
    assert export(capsys, "mat", lab, "-o", out) == (1, "", f"vind: error: {out}: {FORCE}\n")
    assert out.read_bytes() == b"kept"
    code, stdout, _ = export(capsys, "mat", lab, "-o", out, "--force")
    assert code == 0 and stdout.endswith(f"wrote {out}\n")
    assert out.read_bytes() != b"kept"


def test_mat_never_writes_over_its_input(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    lab = replay_folder(tmp_path / "lab", "ekf")
    tum = lab / "ekf.tum"
    before = tum.read_bytes()
    code, _, err = export(capsys, "mat", lab, "-o", tum, "--force")
    assert (code, err) == (1, f"vind: error: {tum}: is inside the input folder {lab}; name an "
                              "output outside it\n")  # fmt: skip
    code, _, err = export(capsys, "mat", tum, "-o", tum, "--force")
    assert (code, err) == (1, f"vind: error: {tum}: is an input of this command; name another "
                              "output\n")  # fmt: skip
    assert tum.read_bytes() == before


def test_mat_to_a_folder_says_so(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    lab = replay_folder(tmp_path / "lab", "ekf")
    folder = tmp_path / "adir"
    folder.mkdir()
    code, _, err = export(capsys, "mat", lab, "-o", folder)
    assert (code, err) == (1, f"vind: error: {folder}: is a folder; name the file to write\n")


def test_kitti_refuses_an_existing_output_unless_force(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    lab = replay_folder(tmp_path / "lab", "ekf")
    out = tmp_path / "k.txt"
    assert export(capsys, "kitti", lab, "-o", out)[0] == 0
    # the times file alone is in the way too
    out.unlink()
    times = tmp_path / "k.times.txt"
    assert export(capsys, "kitti", lab, "-o", out) == (1, "", f"vind: error: {times}: {FORCE}\n")
    assert not out.exists()
    code, stdout, _ = export(capsys, "kitti", lab, "-o", out, "--force")
    assert (code, stdout) == (0, f"wrote {out} and {times} (5 poses)\n")
    tum = lab / "ekf.tum"
    code, _, err = export(capsys, "kitti", tum, "-o", tum, "--force")
    assert (code, err) == (1, f"vind: error: {tum}: is an input of this command; name another "
                              "output\n")  # fmt: skip


def test_kitti_of_several_trajectories_is_a_folder_and_says_it(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    lab = replay_folder(tmp_path / "lab", "ekf", "second")
    out = tmp_path / "k3.txt"
    code, stdout, _ = export(capsys, "kitti", lab, "-o", out)
    assert code == 0
    assert stdout.splitlines()[0] == f"{out}: a folder of 2 KITTI pose files, one per trajectory"
    assert sorted(p.name for p in out.iterdir()) == [
        "ekf.times.txt", "ekf.txt", "second.times.txt", "second.txt"
    ]  # fmt: skip
    # again: the files in the folder are refused, none rewritten
    code, _, err = export(capsys, "kitti", lab, "-o", out)
    assert (code, err) == (1, f"vind: error: {out / 'ekf.txt'}: {FORCE}\n")
    assert export(capsys, "kitti", lab, "-o", out, "--force")[0] == 0
    # a file cannot be that folder
    single = tmp_path / "single.txt"
    single.write_text("kept")
    code, _, err = export(capsys, "kitti", lab, "-o", single, "--force")
    assert (code, err) == (1, f"vind: error: {single}: is a file; 2 trajectories are written as "
                              "a folder of <name>.txt: name a folder\n")  # fmt: skip
    assert single.read_text() == "kept"


def test_kitti_of_a_data_sets_ground_truth(
    shared_data: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    # CMU Plaza's truth is no filter output: it is read as vind evaluate reads references
    mat = shared_data / "range_beacons" / "plaza_cmu" / "Plaza1_.mat"
    out = tmp_path / "plaza1.txt"
    assert main(["export", "kitti", str(mat), "-o", str(out)]) == 0
    assert "(9658 poses)" in capsys.readouterr().out
    assert len(out.read_text(encoding="utf-8").splitlines()) == 9658
    # a file that is neither says what each reading found
    bad = tmp_path / "bad.txt"
    bad.write_text("not a trajectory\n", encoding="utf-8")
    assert main(["export", "kitti", str(bad), "-o", str(tmp_path / "b.txt")]) == 1
    assert "neither a trajectory (" in capsys.readouterr().err
