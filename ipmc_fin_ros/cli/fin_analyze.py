"""fin_analyze: summarise a recording without a running graph; write plots and CSV.

Usage::

    fin_analyze FILE.mcap [--json] [--out DIR] [--no-plots] [--no-csv]

Per fin (``/fin/<side>/...``): the drive frequency the controller locked to and when, flapping
amplitude, mean thrust, electrical power when the drive current is recorded; for the vehicle
(``/vehicle/odom``): distance, speed and heading. Plots (``fins_timeseries.png``,
``fins_cycle.png``, ``vehicle.png``) and CSV files (``summary.csv``, one per topic) go to
``--out`` (default ``<FILE without .mcap>_analysis/``). ``--json`` prints the summary as JSON
on stdout.

A truncated or damaged file is analysed as far as it is complete; the tool says how much was
recovered and exits with status 1. Unusable input exits with status 2.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path
from typing import Any

from ipmc_fin_ros.errors import ConfigError
from ipmc_fin_ros.recording.analysis import load_recording, summarize, write_csv, write_plots


def _fmt(v: Any, unit: str = "", scale: float = 1.0, digits: int = 4) -> str:
    if v is None:
        return "n/a"
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, (int, float)):
        return f"{v * scale:.{digits}g}{(' ' + unit) if unit else ''}"
    return str(v)


def _text_report(s: dict[str, Any]) -> str:
    f = s["file"]
    state = "" if f["complete"] else f", INCOMPLETE ({f['bytes_unreadable']} bytes unreadable)"
    lines = [f"recording {f['path']}: {f['messages']} messages, {f['bytes']} bytes{state}"]
    lines.append("topics:")
    for name, t in s["topics"].items():
        lines.append(f"  {name:28s} {t['type']:38s} {t['messages']:8d}  "
                     f"{_fmt(t['rate_hz'], 'Hz'):>10s}  ({t.get('time_base', '')})")
    for side, fin in s["fins"].items():
        lines.append(f"fin {side}:")
        lines.append(f"  locked: {_fmt(fin.get('locked'))}, at t = "
                     f"{_fmt(fin.get('lock_time_s'), 's')} to "
                     f"{_fmt(fin.get('locked_frequency_hz'), 'Hz')}")
        lines.append(f"  drive frequency {_fmt(fin.get('drive_frequency_hz'), 'Hz')}, "
                     f"amplitude {_fmt(fin.get('drive_amplitude_v'), 'V')}")
        lines.append(f"  flapping amplitude {_fmt(fin.get('flapping_amplitude_deg'), 'deg')}, "
                     f"tip amplitude {_fmt(fin.get('tip_amplitude_m'), 'mm', 1e3)}")
        lines.append(f"  mean thrust {_fmt(fin.get('mean_thrust_n'), 'mN', 1e3)}, electrical "
                     f"power {_fmt(fin.get('mean_electrical_power_w'), 'mW', 1e3)}")
    v = s.get("vehicle")
    if v:
        lines.append("vehicle:")
        lines.append(f"  distance {_fmt(v['distance_m'], 'm')} in {_fmt(v['duration_s'], 's')}, "
                     f"mean speed {_fmt(v['mean_speed_m_s'], 'mm/s', 1e3)}, final speed "
                     f"{_fmt(v['final_speed_m_s'], 'mm/s', 1e3)}")
        lines.append(f"  heading {_fmt(v['initial_heading_deg'], 'deg')} -> "
                     f"{_fmt(v['final_heading_deg'], 'deg')} (change "
                     f"{_fmt(v['heading_change_deg'], 'deg')})")
    d = s.get("diagnostics")
    if d:
        lines.append(f"diagnostics: {d['status_counts']}"
                     + (f", not OK: {d['non_ok']}" if d["non_ok"] else ""))
    return "\n".join(lines)


def _clean(obj: Any) -> Any:
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    if isinstance(obj, dict):
        return {k: _clean(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_clean(v) for v in obj]
    return obj


def main(argv: list[str] | None = None) -> int:
    """Console entry point; returns the exit code."""
    p = argparse.ArgumentParser(prog="fin_analyze", description=__doc__.split("\n")[0])
    p.add_argument("file", help="recording (.mcap file or rosbag2 bag directory)")
    p.add_argument("--json", action="store_true", help="print the summary as JSON")
    p.add_argument("--out", default="", help="directory for plots and CSV")
    p.add_argument("--no-plots", action="store_true")
    p.add_argument("--no-csv", action="store_true")
    args = p.parse_args(list(sys.argv[1:] if argv is None else argv))
    try:
        rec = load_recording(args.file)
    except ConfigError as exc:
        print(f"fin_analyze: {exc}", file=sys.stderr)
        return 2
    summary = summarize(rec)
    out = Path(args.out) if args.out else rec.path.with_name(rec.path.stem + "_analysis")
    files: list[Path] = []
    try:
        if not args.no_csv:
            files += write_csv(rec, summary, out)
        if not args.no_plots:
            files += write_plots(rec, summary, out)
    except OSError as exc:
        print(f"fin_analyze: out: cannot write to {out}: {exc}", file=sys.stderr)
        return 2
    summary["outputs"] = [str(f) for f in files]
    if args.json:
        print(json.dumps(_clean(summary), indent=2))
    else:
        print(_text_report(summary))
        if files:
            print(f"wrote {len(files)} files to {out}")
    if not rec.report.complete:
        print(f"fin_analyze: error: recording damaged, analysed what was complete: "
              f"{rec.report.summary()}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
