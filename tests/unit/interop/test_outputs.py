"""The refusal of an existing output, shared by ``vind convert`` and ``vind record``."""

from __future__ import annotations

from pathlib import Path

import pytest

from vind.errors import InteropError
from vind.interop.outputs import refuse_existing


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
