"""``vind report``: a replay's output as one HTML page with its figures (PNG).

From the folder ``vind replay`` wrote (``<filter>.tum``, ``<filter>_state.csv``,
``summary.json``), per filter: the trajectory against a reference, the error per axis with its
±3σ band (from the state's standard deviations), the covariance ellipses. With the
configuration (``--config``) the filters are run once more over the recording (the
``summary.json``'s source), message by message through the same core the live node uses, to
get what the batch replay does not keep: the NIS of every measurement update per stream,
against the two-sided 95 % bounds of χ² with the update's degrees of freedom (the check that
tells a user whether the noise values are right), and the sensors' timing (rate, jitter,
receive delay, sequence gaps).
"""

from __future__ import annotations

import html
import json
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from vind.errors import ConfigError

__all__ = ["NisSeries", "StreamTiming", "nis_series", "stream_timing", "write_report"]


@dataclass
class NisSeries:
    """The NIS of every update of one stream (``stamps_ns``, ``nis``, ``dof`` per update)."""

    stream: str
    stamps_ns: list[int] = field(default_factory=list)
    nis: list[float] = field(default_factory=list)
    dof: list[int] = field(default_factory=list)

    def inside(self) -> float:
        """Fraction of the updates inside the two-sided 95 % χ² bounds of their dof."""
        from scipy.stats import chi2

        if not self.nis:
            return math.nan
        d = np.asarray(self.dof)
        x = np.asarray(self.nis)
        return float(np.mean((x >= chi2.ppf(0.025, d)) & (x <= chi2.ppf(0.975, d))))


@dataclass(frozen=True)
class StreamTiming:
    """The timing of one recorded stream."""

    stream: str
    messages: int
    rate_hz: float  # from the stamps' span
    jitter_ms: float  # std of the stamp intervals
    max_gap_ms: float
    delay_ms: float  # mean receive time − stamp (NaN without receive times)
    max_delay_ms: float
    backwards: int  # stamps not after their predecessor
    lost: int  # gaps in the sequence numbers


def stream_timing(
    name: str, stamps_ns: Any, receive_ns: Any = None, seq: Any = None
) -> StreamTiming:
    """Timing of a stream from its stamps (and receive times and sequence numbers if known)."""
    t = np.asarray(stamps_ns, dtype=np.int64)
    dt = np.diff(t) * 1e-9
    span = (t[-1] - t[0]) * 1e-9 if len(t) > 1 else 0.0
    delay = math.nan
    max_delay = math.nan
    if receive_ns is not None and len(receive_ns) == len(t) and len(t):
        d = (np.asarray(receive_ns, dtype=np.int64) - t) * 1e-6
        delay, max_delay = float(np.mean(d)), float(np.max(d))
    lost = 0
    if seq is not None and len(seq) > 1:
        ds = np.diff(np.asarray(seq, dtype=np.int64))
        lost = int(np.sum(ds[ds > 1] - 1))
    return StreamTiming(
        name,
        len(t),
        (len(t) - 1) / span if span > 0 else math.nan,
        float(np.std(dt)) * 1e3 if len(dt) else math.nan,
        float(np.max(dt)) * 1e3 if len(dt) else math.nan,
        delay,
        max_delay,
        int(np.sum(dt <= 0)),
        lost,
    )


def nis_series(config: Any, recording: Any, filter_name: str) -> dict[str, NisSeries]:
    """Run one filter over a recording message by message; the NIS of every update by stream.

    The messages go to the core in its own event order, (stamp + the stream's
    ``time_offset_s``, stream, sequence number), the order ``vind replay`` fuses them in: fed
    by their raw stamps, a stream with a clock offset arrives ahead of (or behind) the inputs
    it is predicted with, and the core rewinds and re-applies it later, so the NIS seen when it
    was pushed would not be the one it finally counts. In this order nothing is rewound, and
    every NIS (and its count) is the replay's.
    """
    from vind.apps.replay import _recorded_beacons, bind_streams
    from vind.fusion.plan import build_fusion

    plan = build_fusion(
        config, filter_name, None, _recorded_beacons(config, filter_name, recording)
    )
    core = plan.core
    streams = bind_streams(plan, config, recording)
    which, rows = core_event_order(core, streams)
    out: dict[str, NisSeries] = {}
    for k, i in zip(which.tolist(), rows.tolist(), strict=True):
        name, batch = streams[k]
        st = core.stats[name]
        before = st.nis_count
        msg = batch.message(i)
        core.push(name, msg)
        if st.nis_count > before:  # this message was fused (or gated) with a NIS
            s = out.setdefault(name, NisSeries(name))
            s.stamps_ns.append(msg.stamp_ns + core.time_offset_ns(name))  # the filter's clock
            s.nis.append(float(st.last_nis))
            # the components the update used (the message's mask and the configured one), as
            # the core counted them: the χ² bounds of this NIS
            s.dof.append(int(st.last_nis_dof))
    return out


def core_event_order(core: Any, streams: Sequence[tuple[str, Any]]) -> tuple[Any, Any]:
    """(which stream, row in its batch) of every message in the fusion core's event order:
    by the stamp shifted by the stream's time offset, then the stream's index in the core,
    then the sequence number (the key :meth:`vind.fusion.FusionCore.push` orders events by, and
    :func:`vind.fusion.batch.run_sequence` sorts by)."""
    stamps, index, seqs, which, rows = [], [], [], [], []
    for k, (name, b) in enumerate(streams):
        n = len(b.stamps_ns)
        stamps.append(np.asarray(b.stamps_ns, dtype=np.int64) + core.time_offset_ns(name))
        index.append(np.full(n, core.stream_index(name), dtype=np.int64))
        seqs.append(np.arange(n, dtype=np.int64) if b.seq is None else b.seq.astype(np.int64))
        which.append(np.full(n, k, dtype=np.int64))
        rows.append(np.arange(n, dtype=np.int64))
    if not streams:
        empty = np.zeros(0, dtype=np.int64)
        return empty, empty
    order = np.lexsort((np.concatenate(seqs), np.concatenate(index), np.concatenate(stamps)))
    return np.concatenate(which)[order], np.concatenate(rows)[order]


def _figure_trajectory(est: Any, ref: Any, path: Path) -> None:
    from vind.tools.plot import plot_trajectories, save_figure

    fig = plot_trajectories([est], ref, title=f"{est.name}: trajectory")
    save_figure(fig, path)


def position_states(motion_model: str, table: Any) -> tuple[str, ...]:
    """The state CSV's columns holding the body position, axis by axis (x, y[, z] of the
    world): the motion model's ``position_states`` from the layout table (``px, py, pz`` for
    ``imu3d``, ``x, y`` for the planar models); for a model without a layout there (``linear``,
    a plug-in without one) the CSV's own names (``x, y, z`` / ``px, py, pz`` / ``x, y``).
    Only those with a standard deviation column are returned: the bands need it."""
    from vind.errors import EstimationError
    from vind.models import MOTION_MODEL_REGISTRY

    try:
        layout = MOTION_MODEL_REGISTRY.get(motion_model).layout
    except EstimationError:  # a model this installation does not know (a missing plug-in)
        layout = None
    names = layout.position_states if layout is not None and layout.position_states else ()
    if names and all(n in table.sigma_names for n in names):
        return tuple(names)
    return tuple(table.position_axes())


def _figure_errors(
    est: Any, table: Any, ref: Any, axes: Sequence[str], path: Path
) -> dict[str, float]:
    """Error per axis against the reference interpolated to the estimate's stamps, with ±3σ
    (``axes``: the state CSV's position columns, world x, y[, z] in order)."""
    from vind.errors import InteropError
    from vind.tools.plot import new_figure, plot_style, save_figure

    if not axes:
        raise InteropError(
            f"{table.path.name} has no position standard deviations (covariance components: "
            f"{', '.join(table.sigma_names)})"
        )
    if len(table) != len(est):
        raise InteropError(
            f"{table.path.name} has {len(table)} rows for the {len(est)} poses of {est.name}"
        )
    t = est.stamps_ns
    inside = (t >= ref.stamps_ns[0]) & (t <= ref.stamps_ns[-1])
    if not np.any(inside):
        raise InteropError(
            f"{est.name} and the reference {ref.name} do not overlap in time (are the clocks "
            "on the same base?)"
        )
    ts = (t[inside] - t[0]) * 1e-9
    share: dict[str, float] = {}
    with plot_style():
        fig = new_figure(8, 2.2 * len(axes))
        for k, column in enumerate(axes):
            a = "xyz"[k]  # the world axis this column holds
            ax = fig.add_subplot(len(axes), 1, k + 1)
            r = np.interp(t[inside], ref.stamps_ns, ref.position_m[:, k])
            e = est.position_m[inside, k] - r
            s = 3 * table.sigma(column)[inside]
            ax.fill_between(ts, -s, s, color="tab:blue", alpha=0.2, label="±3σ")
            ax.plot(ts, e, color="tab:blue", lw=0.8, label=f"error {a}")
            ax.axhline(0, color="black", lw=0.5)
            ax.set_ylabel(f"{a} error [m]")
            ax.legend(loc="upper right", fontsize=7)
            share[a] = float(np.mean(np.abs(e) <= s)) if len(e) else math.nan
        fig.axes[-1].set_xlabel("time [s]")
        fig.suptitle(f"{est.name}: error per axis against the reference, with ±3σ")
    save_figure(fig, path)
    return share


def _figure_ellipses(est: Any, table: Any, ref: Any, axes: Sequence[str], path: Path) -> None:
    from vind.tools.consistency import covariance_from_sigmas
    from vind.tools.plot import plot_covariance_ellipses, save_figure

    cov = covariance_from_sigmas(np.column_stack([table.sigma(a) for a in axes[:2]]))
    every = max(1, len(est.stamps_ns) // 40)
    fig = plot_covariance_ellipses(
        est, cov, every=every, n_sigma=2.0, reference=ref, title=f"{est.name}: 2σ x–y ellipses"
    )
    save_figure(fig, path)


def _figure_nis(name: str, series: dict[str, NisSeries], t0_ns: int, path: Path) -> None:
    from scipy.stats import chi2

    from vind.tools.plot import new_figure, plot_style, save_figure

    with plot_style():
        fig = new_figure(8, 2.0 * max(len(series), 1))
        for j, s in enumerate(series.values()):
            ax = fig.add_subplot(len(series), 1, j + 1)
            ts = (np.asarray(s.stamps_ns) - t0_ns) * 1e-9
            ax.plot(ts, s.nis, ".", ms=2, color="tab:blue", label="NIS")
            d = np.asarray(s.dof)
            order = np.argsort(ts)
            ax.plot(
                ts[order], chi2.ppf(0.975, d)[order], color="tab:red", lw=0.8, label="χ² 97.5 %"
            )
            ax.plot(
                ts[order],
                chi2.ppf(0.025, d)[order],
                color="tab:red",
                lw=0.8,
                ls="--",
                label="χ² 2.5 %",
            )
            ax.plot(ts[order], d[order], color="black", lw=0.6, label="expected (dof)")
            ax.set_yscale("log")
            ax.set_ylabel(s.stream)
            ax.set_title(
                f"{s.stream}: {len(s.nis)} updates, mean {np.mean(s.nis):.2f} (expected "
                f"{np.mean(d):.1f}), {100 * s.inside():.0f} % inside the 95 % bounds",
                fontsize=8,
            )
            ax.legend(loc="upper right", fontsize=6)
        if series:
            fig.axes[-1].set_xlabel("time [s]")
        fig.suptitle(f"{name}: NIS per measurement stream")
    save_figure(fig, path)


def _figure_timing(timings: Sequence[StreamTiming], path: Path) -> None:
    from vind.tools.plot import new_figure, plot_style, save_figure

    with plot_style():
        fig = new_figure(8, 3)
        names = [t.stream for t in timings]
        y = np.arange(len(names))
        ax = fig.add_subplot(1, 2, 1)
        ax.barh(y, [t.rate_hz for t in timings], color="tab:blue")
        ax.set_yticks(y, names, fontsize=7)
        ax.set_xlabel("rate [Hz]")
        ax2 = fig.add_subplot(1, 2, 2)
        ax2.barh(y - 0.2, [t.jitter_ms for t in timings], 0.4, label="jitter (std) [ms]")
        delays = [0.0 if math.isnan(t.delay_ms) else t.delay_ms for t in timings]
        ax2.barh(y + 0.2, delays, 0.4, label="receive delay [ms]")
        ax2.set_yticks(y, [""] * len(names))
        ax2.legend(fontsize=7)
        fig.suptitle("sensor timing")
    save_figure(fig, path)


_PAGE = """<!doctype html>
<html lang="en"><head><meta charset="utf-8"><title>{title}</title>
<style>
body{{font-family:sans-serif;max-width:1000px;margin:1em auto;color:#222}}
table{{border-collapse:collapse;font-size:13px;margin:.5em 0}}
td,th{{border:1px solid #ccc;padding:2px 6px;text-align:right}}
td:first-child,th:first-child{{text-align:left}}
figure{{margin:1em 0}} img{{max-width:100%}} figcaption{{font-size:13px;color:#555}}
.note{{color:#a50}}
</style></head>
<body data-figures="{count}">
<h1>{title}</h1>
{body}
<script>
window.addEventListener("load", function () {{
  var imgs = document.querySelectorAll("img");
  var ok = 0;
  imgs.forEach(function (im) {{
    var good = im.complete && im.naturalWidth > 0;
    im.setAttribute("data-rendered", good ? "yes" : "no");
    if (good) {{ ok += 1; }}
  }});
  document.body.setAttribute("data-rendered", ok + "/" + imgs.length);
}});
</script>
</body></html>
"""


def _table(header: Sequence[str], rows: Sequence[Sequence[Any]]) -> str:
    def cell(v: Any) -> str:
        if isinstance(v, float):
            return "-" if not math.isfinite(v) else f"{v:.3g}"
        return html.escape(str(v))

    head = "".join(f"<th>{html.escape(h)}</th>" for h in header)
    body = "".join("<tr>" + "".join(f"<td>{cell(v)}</td>" for v in r) + "</tr>" for r in rows)
    return f"<table><tr>{head}</tr>{body}</table>"


def _read_summary(path: Path) -> dict[str, Any]:
    """The replay's ``summary.json`` as a JSON object; a ``ConfigError`` naming the file when it
    is unreadable, not JSON or not the object ``vind replay`` writes (a folder damaged or not a
    replay's)."""
    expected = "expected the JSON object `vind replay ... --output` writes"
    try:
        data = json.loads(path.read_bytes().decode("utf-8"))
    except OSError as err:
        raise ConfigError(f"{path}: cannot read: {err.strerror or err}") from err
    except UnicodeDecodeError as err:
        raise ConfigError(f"{path}: not UTF-8 text ({err.reason}); {expected}") from err
    except json.JSONDecodeError as err:
        why = "empty file" if not err.doc.strip() else f"{err.msg} at line {err.lineno}"
        raise ConfigError(f"{path}: not JSON ({why}); {expected}") from err
    if not isinstance(data, dict):
        kinds = {list: "an array", str: "a string", bool: "a boolean", type(None): "null"}
        got = kinds.get(type(data), "a number")
        raise ConfigError(f"{path}: {expected}, got {got}")
    for name, entry in data.items():
        streams = entry.get("streams", {}) if isinstance(entry, dict) else {}
        if not isinstance(streams, dict) or not all(isinstance(v, dict) for v in streams.values()):
            raise ConfigError(f"{path}: {name}.streams: {expected}, with a table per stream")
    return data


def write_report(
    out_dir: Path,
    *,
    reference: Path | None = None,
    config: Path | None = None,
    recording: Path | None = None,
    topic: str | None = None,
    datum: tuple[float, float, float] | None = None,
    reference_frame: Any = None,
) -> Path:
    """Write ``report.html`` and its PNGs into ``out_dir`` (a ``vind replay`` output folder);
    returns the page's path.

    ``reference`` is read as ``vind evaluate`` reads its ``--reference``
    (:func:`vind.tools.references.read_reference`: TUM, ASL/EuRoC poses or their folder, a
    data set's own ground truth such as the Labyrinth folder or ``*_GT.txt`` and the Plaza
    ``.mat``, a bag's NavSatFix as ENU about ``datum`` from ``topic``).
    ``reference_frame`` (a :class:`vind.tools.references.ReferenceFrame`) is where the
    reference sensor sits on the body and its clock offset, as ``vind evaluate --extrinsic``
    takes it: each estimate is mapped onto that sensor and the reference's stamps put on the
    estimate's clock before they are compared.
    """
    from vind.errors import VindError
    from vind.tools import read_state_csv, read_trajectory
    from vind.tools.references import read_reference

    summary_path = out_dir / "summary.json"
    if not summary_path.is_file():
        raise ConfigError(
            f"{out_dir}: no summary.json; expected the folder `vind replay ... --output` wrote"
        )
    summary = _read_summary(summary_path)
    filters = [k for k, v in summary.items() if isinstance(v, dict) and "streams" in v]
    ref = read_reference(reference, topic=topic, datum=datum) if reference is not None else None
    if ref is not None and reference_frame is not None and reference_frame.time_offset_s:
        from vind.tools.trajectory import PoseTrajectory

        # as a sensor's time_offset_s: the reference's stamps + offset are the body's clock
        shift = round(reference_frame.time_offset_s * 1e9)
        ref = PoseTrajectory(ref.stamps_ns + shift, ref.position_m, ref.q_wxyz, ref.name)
    source = Path(recording) if recording is not None else Path(str(summary.get("source", "")))
    parts: list[str] = [
        f"<p>recording <code>{html.escape(str(source))}</code>, "
        f"{float(summary.get('duration_s', math.nan)):.1f} s"
        + (f"; reference <code>{html.escape(str(reference))}</code>" if reference else "")
        + "</p>"
    ]
    frame_text = ""
    if reference_frame is not None:
        tx, ty, tz = reference_frame.translation_m
        frame_text = (
            f"t ({tx:.4f}, {ty:.4f}, {tz:.4f}) m, q_wxyz "
            f"({', '.join(f'{c:.4f}' for c in reference_frame.q_wxyz)}), clock "
            f"{reference_frame.time_offset_s:+g} s"
            + (f" from {reference_frame.source}" if reference_frame.source else "")
        )
        parts.append(f"<p>reference sensor: {html.escape(frame_text)}</p>")
    figures = 0
    cfg = rec = None
    if config is not None:
        from vind.config import load_config
        from vind.interop import open_recording

        cfg = load_config(config)
        missing = [f for f in filters if f not in cfg.filter_names]
        if missing:
            # the NIS is the run's filters again: another configuration's would be no replay of
            # this run, so say so before the recording is read
            has = ", ".join(cfg.filter_names) or "none"
            raise ConfigError(
                f"{config}: no filter named {', '.join(repr(f) for f in missing)}; the replay "
                f"in {out_dir} ran {', '.join(filters)}, the configuration has {has}: expected "
                "the configuration the replay ran"
            )
        rec = open_recording(source)
        timings = [
            stream_timing(name, b.stamps_ns, _receive(rec, name), b.seq)
            for name, b in sorted(rec.streams.items())
            if len(b) > 1 and not name.endswith("#truth")  # a reference, not a sensor
        ]
        others: list[tuple[str, Any]] = [*rec.ranges.items(), *rec.gnss.items()]
        timings += [
            stream_timing(name, x.stamps_ns, _receive(rec, name))
            for name, x in sorted(others, key=lambda kv: kv[0])
            if len(x.stamps_ns) > 1
        ]
        parts.append("<h2>Sensor timing</h2>")
        parts.append(
            _table(
                [
                    "stream",
                    "messages",
                    "rate Hz",
                    "jitter ms",
                    "max gap ms",
                    "delay ms",
                    "max delay ms",
                    "backwards",
                    "lost",
                ],
                [
                    [
                        t.stream,
                        t.messages,
                        t.rate_hz,
                        t.jitter_ms,
                        t.max_gap_ms,
                        t.delay_ms,
                        t.max_delay_ms,
                        t.backwards,
                        t.lost,
                    ]
                    for t in timings
                ],
            )
        )
        if timings:
            _figure_timing(timings, out_dir / "timing.png")
            parts.append(
                _img(
                    "timing.png",
                    "Rate per stream; jitter (std of the stamp "
                    "intervals) and receive delay (receive time − stamp, where the "
                    "recording keeps receive times).",
                )
            )
            figures += 1
    else:
        parts.append(
            '<p class="note">NIS per update and sensor timing need the configuration: '
            "<code>vind report OUT --config CONFIG</code>.</p>"
        )
    for name in filters:
        s = summary[name]
        tum = out_dir / f"{name}.tum"
        est = read_trajectory(tum, name=name)
        if ref is not None and reference_frame is not None:
            from vind.tools.references import sensor_trajectory

            # the reference sensor's track implied by the estimate (vind evaluate's mapping)
            est = sensor_trajectory(est, reference_frame)
        table = read_state_csv(out_dir / f"{name}_state.csv")
        parts.append(f"<h2>Filter {html.escape(name)} ({html.escape(str(s['motion_model']))})</h2>")
        parts.append(
            _table(
                ["stream", "received", "used", "rejected", "late", "mean NIS"],
                [
                    [k, v["received"], v["applied"], v["gated"], v["late"], v["mean_nis"]]
                    for k, v in s["streams"].items()
                ],
            )
        )
        _figure_trajectory(est, ref, out_dir / f"{name}_trajectory.png")
        parts.append(
            _img(
                f"{name}_trajectory.png",
                "Top view and per-axis positions"
                + (" against the reference." if ref is not None else "."),
            )
        )
        figures += 1
        axes = position_states(str(s["motion_model"]), table)
        if ref is not None:
            try:
                share = _figure_errors(est, table, ref, axes, out_dir / f"{name}_errors.png")
            except VindError as err:
                parts.append(f'<p class="note">errors: {html.escape(str(err))}</p>')
            else:
                text = ", ".join(f"{a}: {100 * v:.0f} %" for a, v in share.items())
                parts.append(
                    _img(
                        f"{name}_errors.png",
                        "Error per axis (estimate − reference "
                        "interpolated to its stamps, no alignment"
                        + (
                            f"; the estimate mapped onto the reference sensor, {frame_text}"
                            if reference_frame is not None
                            else ""
                        )
                        + ") with the filter's "
                        f"±3σ band of the body position; inside the band: {text}.",
                    )
                )
                figures += 1
        if len(axes) >= 2:
            _figure_ellipses(est, table, ref, axes, out_dir / f"{name}_ellipses.png")
            parts.append(
                _img(
                    f"{name}_ellipses.png",
                    "2σ x–y ellipses (from the standard "
                    f"deviations the replay writes, sigma_{axes[0]} and sigma_{axes[1]}: their "
                    "axes are x and y).",
                )
            )
            figures += 1
        if cfg is not None and rec is not None:
            series = nis_series(cfg, rec, name)
            if series:
                t0 = min(x.stamps_ns[0] for x in series.values() if x.stamps_ns)
                _figure_nis(name, series, t0, out_dir / f"{name}_nis.png")
                parts.append(
                    _img(
                        f"{name}_nis.png",
                        "NIS of every update per stream with the "
                        "two-sided 95 % bounds of χ² with its degrees of freedom: "
                        "mostly above the upper bound, the noise is set too small; "
                        "mostly below the lower one, too large.",
                    )
                )
                figures += 1
    page = out_dir / "report.html"
    page.write_text(
        _PAGE.format(
            title=html.escape(f"Vind replay report: {source.name}"),
            count=figures,
            body="\n".join(parts),
        ),
        encoding="utf-8",
    )
    return page


def _receive(rec: Any, stream: str) -> Any:
    """Receive times of a stream (a bag keeps them per topic: ``/imu/data`` for
    ``/imu/data#gyro``)."""
    got = rec.receive_stamps_ns.get(stream)
    return got if got is not None else rec.receive_stamps_ns.get(stream.partition("#")[0])


def _img(src: str, caption: str) -> str:
    return (
        f'<figure><img src="{html.escape(src)}" alt="{html.escape(caption)}">'
        f"<figcaption>{html.escape(caption)}</figcaption></figure>"
    )
