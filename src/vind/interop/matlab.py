"""MATLAB/Octave ``.mat`` files in Vind's documented layout, both ways (scipy.io, MAT v5).

The layout (``docs/interop-matlab.md`` gives it field by field) is one top-level variable per
group, each a struct with one field per stream, named after the stream with every character
MATLAB does not allow in a field name replaced by ``_`` (the original name is kept in the
stream's ``name`` field):

- ``vind_format`` — the text ``vind-mat-1``: what the reader probes for;
- ``sensors.<stream>`` — a message stream: ``name``, ``kind`` (``Pose3D``, ``Twist2D``, ...),
  ``stamps_ns`` (N×1 int64), ``t_s`` (N×1 double, the same stamps in seconds), ``values``
  (N×k), ``value_names`` (1×k cell), ``components`` (1×m cell, the covariance's and the mask's
  order), ``covariance`` (N×m×m), ``mask`` (N×1 uint32, bit i = component i used),
  ``frame_id``, ``source_id``, ``seq`` (N×1 uint64);
- ``ranges.<name>`` — ranges to beacons: ``stamps_ns``, ``t_s``, ``range_m``, ``variance_m2``
  (NaN = not given), ``beacon_id`` (N×1 int64), ``beacon_ids`` (B×1), ``beacon_positions``
  (B×3, z NaN for beacons surveyed in the plane), ``frame_id``;
- ``gnss.<topic>`` — raw fixes: ``stamps_ns``, ``t_s``, ``lat_lon_alt`` (N×3, deg, deg, m),
  ``covariance_enu`` (N×3×3), ``status`` (N×1 int64), ``frame_id``;
- ``filters.<filter>`` — a filter's output: ``name``, ``stamps_ns``, ``t_s``, ``position_m``
  (N×3), ``q_wxyz`` (N×4, NaN when it has none), ``state`` (N×n), ``state_names`` (1×n cell),
  ``sigma`` (N×m), ``sigma_names`` (1×m cell).

Reading (:func:`read_mat`, the ``vind-mat`` reader of the registry) is lenient where a MATLAB
user's own file would differ: ``stamps_ns`` may be missing when ``t_s`` is given (MATLAB's
doubles cannot hold epoch nanoseconds exactly, so exported files carry both), ``covariance`` may
be one m×m for every row or missing (zero: the sensor's configured noise applies), ``mask``
missing means every component, names are optional. Everything else is checked, and an error
names the file, the stream and the field.

Files are MAT v5 (compressed), which MATLAB and GNU Octave both load. MAT v5 cannot hold a
variable over 2 GB: above that the file is written as MAT v7.3 (HDF5, through ``hdf5storage``,
the ``matlab`` extra), which MATLAB loads and Octave cannot; both versions are read back.
"""

from __future__ import annotations

import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from vind.errors import InteropError, MessageError
from vind.interop.reader_spec import ReaderSpec
from vind.interop.recording import GnssBatch, RangeBatch, Recording
from vind.layouts import MESSAGE_LAYOUTS, MessageKind
from vind.msg import MessageBatch

__all__ = [
    "FORMAT",
    "READERS",
    "FilterSeries",
    "accepts_mat",
    "field_name",
    "read_mat",
    "write_mat",
]

#: The value of ``vind_format`` in every file of this layout.
FORMAT = "vind-mat-1"
#: MAT v5 stores sizes in 32 bits: no variable may exceed this.
MAT5_LIMIT_BYTES = 2**31 - 1


@dataclass(frozen=True, eq=False)
class FilterSeries:
    """A filter's output for the file: poses and, if known, the full state with its sigmas.

    Attributes:
        name: the filter's name.
        stamps_ns: (N,) int64.
        position_m: (N, 3).
        q_wxyz: (N, 4) or ``None``.
        state_names, state: the state components and their (N, n) values.
        sigma_names, sigma: the covariance components and their (N, m) standard deviations.
    """

    name: str
    stamps_ns: NDArray[np.int64]
    position_m: NDArray[np.float64]
    q_wxyz: NDArray[np.float64] | None = None
    state_names: tuple[str, ...] = ()
    state: NDArray[np.float64] | None = None
    sigma_names: tuple[str, ...] = ()
    sigma: NDArray[np.float64] | None = None


def field_name(name: str, taken: set[str]) -> str:
    """A MATLAB field name for ``name``: letters, digits and ``_``, starting with a letter, at
    most 63 characters, not in ``taken`` (then suffixed ``_2``, ``_3``, ...)."""
    base = re.sub(r"[^A-Za-z0-9_]", "_", name).strip("_") or "stream"
    if not base[0].isalpha():
        base = f"s_{base}"
    base = base[:60]
    out, k = base, 2
    while out in taken:
        out = f"{base}_{k}"
        k += 1
    taken.add(out)
    return out


def _cell(names: Sequence[str]) -> NDArray[np.object_]:
    # an object array becomes a cell array; a list of str would become a padded char matrix
    out = np.empty((1, len(names)), dtype=object)
    for i, n in enumerate(names):
        out[0, i] = n
    return out


def _col(a: NDArray[Any]) -> NDArray[Any]:
    return np.asarray(a).reshape(-1, 1)


def _stream_struct(name: str, b: MessageBatch) -> dict[str, Any]:
    spec = MESSAGE_LAYOUTS[b.kind]
    seq = b.seq if b.seq is not None else np.arange(len(b), dtype=np.uint64)
    return {
        "name": name,
        "kind": b.kind.value,
        "stamps_ns": _col(b.stamps_ns.astype(np.int64)),
        "t_s": _col(b.stamps_ns / 1e9),
        "values": np.asarray(b.values, dtype=np.float64).reshape(len(b), -1),
        "value_names": _cell(spec.value_names),
        "components": _cell(spec.components),
        "covariance": np.asarray(b.covariance, dtype=np.float64),
        "mask": _col(b.mask.astype(np.uint32)),
        "frame_id": b.frame_id,
        "source_id": b.source_id,
        "seq": _col(np.asarray(seq, dtype=np.uint64)),
    }


def _ranges_struct(name: str, r: RangeBatch) -> dict[str, Any]:
    ids = sorted(r.beacons)
    pos = np.full((len(ids), 3), np.nan)
    for i, k in enumerate(ids):
        p = r.beacons[k]
        pos[i, : len(p)] = p
    return {
        "name": name,
        "stamps_ns": _col(r.stamps_ns.astype(np.int64)),
        "t_s": _col(r.stamps_ns / 1e9),
        "range_m": _col(r.range_m),
        "variance_m2": _col(r.variance_m2),
        "beacon_id": _col(r.beacon_id.astype(np.int64)),
        "beacon_ids": _col(np.array(ids, dtype=np.int64)),
        "beacon_positions": pos,
        "frame_id": r.frame_id,
    }


def _gnss_struct(name: str, g: GnssBatch) -> dict[str, Any]:
    return {
        "name": name,
        "stamps_ns": _col(g.stamps_ns.astype(np.int64)),
        "t_s": _col(g.stamps_ns / 1e9),
        "lat_lon_alt": np.asarray(g.lat_lon_alt, dtype=np.float64),
        "covariance_enu": np.asarray(g.covariance_enu, dtype=np.float64),
        "status": _col(g.status.astype(np.int64)),
        "frame_id": g.frame_id,
    }


def _filter_struct(f: FilterSeries) -> dict[str, Any]:
    n = int(f.stamps_ns.shape[0])
    q = f.q_wxyz if f.q_wxyz is not None else np.full((n, 4), np.nan)
    state = f.state if f.state is not None else np.zeros((n, 0))
    sigma = f.sigma if f.sigma is not None else np.zeros((n, 0))
    return {
        "name": f.name,
        "stamps_ns": _col(f.stamps_ns.astype(np.int64)),
        "t_s": _col(f.stamps_ns / 1e9),
        "position_m": np.asarray(f.position_m, dtype=np.float64).reshape(n, 3),
        "q_wxyz": np.asarray(q, dtype=np.float64).reshape(n, 4),
        "state": np.asarray(state, dtype=np.float64).reshape(n, -1),
        "state_names": _cell(f.state_names),
        "sigma": np.asarray(sigma, dtype=np.float64).reshape(n, -1),
        "sigma_names": _cell(f.sigma_names),
    }


def _group(items: Mapping[str, Any]) -> dict[str, Any]:
    taken: set[str] = set()
    return {field_name(k, taken): v for k, v in items.items()}


def _nbytes(obj: Any) -> int:
    if isinstance(obj, dict):
        return sum(_nbytes(v) for v in obj.values())
    if isinstance(obj, np.ndarray) and obj.dtype != object:
        return int(obj.nbytes)
    return 64


def write_mat(
    path: str | Path,
    recording: Recording | None = None,
    filters: Sequence[FilterSeries] = (),
    *,
    v73_above_bytes: int = MAT5_LIMIT_BYTES,
) -> Path:
    """Write a recording's streams, ranges and fixes and filters' outputs in Vind's layout.

    Args:
        path: the ``.mat`` file to write.
        recording: the sensor data (``None``: filters only).
        filters: the filters' outputs.
        v73_above_bytes: a variable larger than this makes the file MAT v7.3 (default: MAT
            v5's limit, 2 GiB).

    Returns:
        The path written.

    Raises:
        InteropError: nothing to write, MAT v7.3 needed but ``hdf5storage`` missing, or the
            file cannot be written.
    """
    import scipy.io

    out = Path(path)
    doc: dict[str, Any] = {"vind_format": FORMAT}
    if recording is not None:
        if recording.streams:
            doc["sensors"] = _group({k: _stream_struct(k, b) for k, b in recording.streams.items()})
        if recording.ranges:
            doc["ranges"] = _group({k: _ranges_struct(k, r) for k, r in recording.ranges.items()})
        if recording.gnss:
            doc["gnss"] = _group({k: _gnss_struct(k, g) for k, g in recording.gnss.items()})
    if filters:
        doc["filters"] = _group({f.name: _filter_struct(f) for f in filters})
    if len(doc) == 1:
        raise InteropError(f"{out}: nothing to export (no streams, ranges, fixes or filters)")
    if not out.parent.is_dir():
        raise InteropError(f"{out}: cannot write: no folder {out.parent}")
    if any(_nbytes(v) > v73_above_bytes for v in doc.values()):
        _write_v73(out, doc)
        return out
    try:
        scipy.io.savemat(out, doc, do_compression=True, oned_as="column", long_field_names=True)
    except OSError as err:
        raise InteropError(f"{out}: cannot write: {err.strerror or err}") from err
    return out


def _write_v73(out: Path, doc: dict[str, Any]) -> None:
    try:
        import hdf5storage
    except ImportError as err:
        raise InteropError(
            f"{out}: over 2 GiB, so MAT v7.3, which needs hdf5storage (pip install "
            "'vind[matlab]'); or export fewer streams per file"
        ) from err
    try:
        # matlab_compatible: the MATLAB header, transposed arrays and MATLAB_class attributes
        hdf5storage.savemat(
            str(out), doc, format="7.3", matlab_compatible=True, store_python_metadata=False
        )
    except OSError as err:
        raise InteropError(f"{out}: cannot write: {err}") from err


def _is_v73(path: Path) -> bool:
    with path.open("rb") as f:
        return f.read(10) == b"MATLAB 7.3"


def _load_v73(path: Path) -> dict[str, Any]:
    try:
        import hdf5storage
    except ImportError as err:
        raise InteropError(
            f"{path}: a MAT v7.3 (HDF5) file; reading it needs hdf5storage "
            "(pip install 'vind[matlab]')"
        ) from err
    try:
        data: dict[str, Any] = hdf5storage.loadmat(str(path))
    except (OSError, ValueError, KeyError, TypeError) as err:
        raise InteropError(f"{path}: cannot read as a MAT v7.3 file: {err}") from err
    return data


# --- reading ----------------------------------------------------------------------------------


def accepts_mat(path: Path) -> bool:
    """A ``.mat`` file with a ``vind_format`` variable."""
    if not (path.is_file() and path.suffix.lower() == ".mat"):
        return False
    import scipy.io
    from scipy.io.matlab import MatReadError

    try:
        if _is_v73(path):
            import h5py

            with h5py.File(path, "r") as f:
                return "vind_format" in f
        names = {entry[0] for entry in scipy.io.whosmat(str(path))}
    except (MatReadError, ValueError, OSError, TypeError, ImportError):
        return False
    return "vind_format" in names


class _Fields:
    """One struct of a loaded file, with errors that name the file and the field."""

    def __init__(self, path: Path, where: str, struct: Any) -> None:
        self.path, self.where, self.s = path, where, struct
        self.names: tuple[str, ...] = tuple(struct.dtype.names or ())

    def fail(self, key: str, what: str) -> InteropError:
        return InteropError(f"{self.path}: {self.where}.{key}: {what}")

    def has(self, key: str) -> bool:
        return key in self.names and np.asarray(self.s[key]).size > 0

    def raw(self, key: str) -> Any:
        return self.s[key]

    def text(self, key: str, default: str | None = None) -> str:
        if not self.has(key):
            if default is not None:
                return default
            raise self.fail(key, "missing (expected a text)")
        v = np.asarray(self.s[key])
        if v.dtype.kind != "U":
            raise self.fail(key, f"expected a text, got {v.dtype} of shape {v.shape}")
        return "".join(str(c) for c in v.reshape(-1)).strip()

    def names_of(self, key: str) -> tuple[str, ...] | None:
        if not self.has(key):
            return None
        v = np.asarray(self.s[key])
        if v.dtype == object:
            return tuple("".join(str(c) for c in np.asarray(e).reshape(-1)) for e in v.reshape(-1))
        if v.dtype.kind == "U":  # a char matrix: one padded row per name
            return (
                tuple(str(r).strip() for r in v.reshape(v.shape[0], -1))
                if v.ndim > 1
                else (str(v.reshape(-1)[0]).strip(),)
            )
        raise self.fail(key, f"expected a cell array of texts, got {v.dtype}")

    def array(self, key: str, *, required: bool = True) -> NDArray[Any] | None:
        if not self.has(key):
            if required:
                raise self.fail(key, "missing")
            return None
        v = np.asarray(self.s[key])
        if v.dtype.kind not in "biuf":
            raise self.fail(key, f"expected numbers, got {v.dtype}")
        return v

    def stamps(self, n_hint: int | None = None) -> NDArray[np.int64]:
        v = self.array("stamps_ns", required=False)
        if v is not None:
            if v.dtype.kind == "f" and not np.all(v == np.round(v)):
                raise self.fail("stamps_ns", "expected integer nanoseconds")
            return v.reshape(-1).astype(np.int64)
        t = self.array("t_s", required=False)
        if t is None:
            raise self.fail("stamps_ns", "missing, and no t_s (seconds) either")
        if not np.all(np.isfinite(t)):
            raise self.fail("t_s", "expected finite seconds")
        return np.round(t.reshape(-1).astype(np.float64) * 1e9).astype(np.int64)


def _structs(path: Path, data: Mapping[str, Any], group: str) -> list[tuple[str, _Fields]]:
    if group not in data:
        return []
    top = np.asarray(data[group])
    if top.dtype.names is None or top.size != 1:
        raise InteropError(f"{path}: {group}: expected a struct with one field per stream")
    top = top.reshape(-1)[0]
    out = []
    for key in top.dtype.names:
        inner = np.asarray(top[key])
        if inner.dtype.names is None or inner.size != 1:
            raise InteropError(f"{path}: {group}.{key}: expected a struct (1×1)")
        out.append((key, _Fields(path, f"{group}.{key}", inner.reshape(-1)[0])))
    return out


def _kind(f: _Fields) -> MessageKind:
    name = f.text("kind")
    for kind in MessageKind:
        if kind.value.lower() == name.lower():
            return kind
    raise f.fail(
        "kind", f"unknown message kind {name!r}; kinds: {', '.join(k.value for k in MessageKind)}"
    )


def _read_stream(f: _Fields) -> MessageBatch:
    kind = _kind(f)
    spec = MESSAGE_LAYOUTS[kind]
    t = f.stamps()
    n = t.shape[0]
    values = f.array("values")
    assert values is not None
    k = len(spec.value_names)
    if values.shape != (n, k) and not (n == 1 and values.size == k):
        raise f.fail(
            "values", f"expected {n}×{k} ({', '.join(spec.value_names)}), got {values.shape}"
        )
    names = f.names_of("value_names")
    if names is not None and names != spec.value_names:
        raise f.fail(
            "value_names", f"expected {list(spec.value_names)} for {kind.value}, got {list(names)}"
        )
    m = len(spec.components)
    cov = f.array("covariance", required=False)
    if cov is None:
        cov = np.zeros((m, m))  # not given: the sensor's configured noise applies
    elif cov.shape == (n, m, m) or (cov.size == n * m * m and n == 1):
        cov = cov.reshape(n, m, m)
    elif cov.shape != (m, m):
        raise f.fail("covariance", f"expected {n}×{m}×{m} or {m}×{m}, got {cov.shape}")
    mask = f.array("mask", required=False)
    mask_v: NDArray[np.int64] | int = (1 << m) - 1
    if mask is not None:
        if mask.size == 1:
            mask_v = int(mask.reshape(-1)[0])
        elif mask.size == n:
            mask_v = mask.reshape(-1).astype(np.int64)
        else:
            raise f.fail("mask", f"expected {n}×1 or one bitfield, got {mask.shape}")
    try:
        b = MessageBatch.build(
            kind,
            t,
            values.reshape(n, k).astype(np.float64),
            cov.astype(np.float64),
            mask_v,
            frame_id=f.text("frame_id", ""),
            source_id=f.text("source_id", ""),
        )
    except MessageError as err:
        raise InteropError(f"{f.path}: {f.where}: {err}") from err
    seq = f.array("seq", required=False)
    if seq is not None and seq.size == n:
        order = np.argsort(t, kind="stable")
        return MessageBatch(
            b.kind, b.stamps_ns, b.values, b.covariance, b.mask, b.frame_id, b.source_id,
            seq.reshape(-1).astype(np.uint64)[order], b.clock,
        )  # fmt: skip
    return b


def _read_ranges(f: _Fields) -> RangeBatch:
    t = f.stamps()
    r = f.array("range_m")
    ids = f.array("beacon_id")
    var = f.array("variance_m2", required=False)
    bids = f.array("beacon_ids")
    bpos = f.array("beacon_positions")
    assert r is not None and ids is not None and bids is not None and bpos is not None
    bids = bids.reshape(-1)
    if bpos.ndim != 2 or bpos.shape[0] != bids.size or bpos.shape[1] not in (2, 3):
        raise f.fail("beacon_positions", f"expected {bids.size}×3 (or ×2), got {bpos.shape}")
    beacons: dict[int, tuple[float, ...]] = {}
    for k, row in zip(bids, bpos, strict=True):
        p = tuple(float(c) for c in row)
        beacons[int(k)] = p[:2] if len(p) == 3 and np.isnan(p[2]) else p
    return RangeBatch.build(
        t,
        r.reshape(-1),
        np.nan if var is None else var.reshape(-1).astype(np.float64),
        ids.reshape(-1),
        beacons,
        frame_id=f.text("frame_id", ""),
        source=f"{f.path}: {f.where}",
    )


def _read_gnss(f: _Fields) -> GnssBatch:
    t = f.stamps()
    n = t.shape[0]
    lla = f.array("lat_lon_alt")
    assert lla is not None
    if lla.shape != (n, 3) and not (n == 1 and lla.size == 3):
        raise f.fail("lat_lon_alt", f"expected {n}×3, got {lla.shape}")
    cov = f.array("covariance_enu", required=False)
    cov3 = np.full((n, 3, 3), np.nan) if cov is None else cov.astype(np.float64).reshape(n, 3, 3)
    st = f.array("status", required=False)
    status = np.zeros(n, dtype=np.int64) if st is None else st.reshape(-1).astype(np.int64)
    order = np.argsort(t, kind="stable")
    return GnssBatch(
        t[order], lla.reshape(n, 3).astype(np.float64)[order], cov3[order], status[order],
        f.text("frame_id", ""),
    )  # fmt: skip


def read_mat(path: Path) -> Recording:
    """Read a ``.mat`` file of Vind's layout (see the module docs) as a recording.

    Raises:
        InteropError: not such a file, or a struct or field that does not fit the layout.
    """
    import scipy.io
    from scipy.io.matlab import MatReadError

    p = Path(path)
    try:
        if _is_v73(p):
            data = _load_v73(p)
        else:
            data = scipy.io.loadmat(
                str(p), squeeze_me=False, struct_as_record=True, mat_dtype=False
            )
    except (MatReadError, ValueError, OSError, TypeError, NotImplementedError) as err:
        raise InteropError(f"{p}: cannot read as a MAT file: {err}") from err
    fmt = data.get("vind_format")
    text = "" if fmt is None else "".join(str(c) for c in np.asarray(fmt).reshape(-1))
    if text != FORMAT:
        raise InteropError(f"{p}: vind_format: expected {FORMAT!r}, got {text or 'nothing'!r}")
    rec = Recording(str(p))
    for key, f in _structs(p, data, "sensors"):
        rec.streams[f.text("name", key)] = _read_stream(f)
    for key, f in _structs(p, data, "ranges"):
        rec.ranges[f.text("name", key)] = _read_ranges(f)
    for key, f in _structs(p, data, "gnss"):
        rec.gnss[f.text("name", key)] = _read_gnss(f)
    if not (rec.streams or rec.ranges or rec.gnss):
        raise InteropError(f"{p}: no sensors, ranges or gnss struct to read")
    return rec


READERS = (
    ReaderSpec(
        "vind-mat",
        "a .mat file in Vind's layout (vind_format 'vind-mat-1': sensors, ranges, gnss)",
        accepts_mat,
        read_mat,
    ),
)
