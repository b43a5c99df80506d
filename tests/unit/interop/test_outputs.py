"""The checks of an output before the work: an existing one refused (``vind convert``, ``vind
record``, ``vind export``, ``vind calibrate``), an input or a folder refused always."""

from __future__ import annotations

from pathlib import Path

import pytest

from vind.errors import InteropError
from vind.interop.outputs import check_output_file, refuse_existing


def test_a_new_output_passes(tmp_path: Path) -> None:
    refuse_existing(tmp_path / "new.mcap")
    refuse_existing(tmp_path / "new.mcap", overwrite_option="--force")


def test_an_existing_file_or_folder_is_refused_by_name(tmp_path: Path) -> None:
    f = tmp_path / "run.mcap"
    f.write_bytes(b"kept")
    with pytest.raises(InteropError) as err:
        refuse_existing(f)
    assert str(err.value) == f"{f}: exists; remove it or name another output"
    (tmp_path / "bag").mkdir()
    with pytest.raises(InteropError, match="bag: exists; remove it or name another output$"):
        refuse_existing(tmp_path / "bag")
    assert f.read_bytes() == b"kept"


def test_the_way_to_overwrite_is_named_when_there_is_one(tmp_path: Path) -> None:
    f = tmp_path / "run.mcap"
    f.touch()
    with pytest.raises(InteropError) as err:
        refuse_existing(f, overwrite_option="--force")
    assert str(err.value) == (
        f"{f}: exists; remove it, name another output or give --force to overwrite it"
    )


def test_a_file_output_is_checked_before_the_work(tmp_path: Path) -> None:
    check_output_file(tmp_path / "new" / "o.mat", inputs=[tmp_path])
    (tmp_path / "o.mat").write_bytes(b"kept")
    with pytest.raises(InteropError, match="o.mat: exists; .* give --force to overwrite it$"):
        check_output_file(tmp_path / "o.mat", overwrite_option="--force")
    check_output_file(tmp_path / "o.mat", force=True)  # an existing file, not an input: allowed
    with pytest.raises(InteropError, match=f"^{tmp_path}: is a folder; name the file to write$"):
        check_output_file(tmp_path, force=True)
    with pytest.raises(InteropError, match="cannot write below .*o.mat, which is a file$"):
        check_output_file(tmp_path / "o.mat" / "x.yaml")
    assert (tmp_path / "o.mat").read_bytes() == b"kept"


def test_an_input_is_refused_even_with_force(tmp_path: Path) -> None:
    lab = tmp_path / "lab"
    lab.mkdir()
    (lab / "ekf.tum").write_text("1 0 0 0 0 0 0 1\n")
    config = tmp_path / "c.yaml"
    config.write_text("version: 1\n")
    # the same file however it is spelt
    with pytest.raises(InteropError, match="c.yaml: is an input of this command; name another"):
        check_output_file(lab / ".." / "c.yaml", inputs=[config], force=True)
    # an existing file inside a folder that is read: the replay's own trajectory
    with pytest.raises(InteropError, match="ekf.tum: is inside the input folder .*lab; name an"):
        check_output_file(lab / "ekf.tum", inputs=[lab], force=True)
    check_output_file(lab / "new.mat", inputs=[lab])  # a new file beside the inputs: allowed
