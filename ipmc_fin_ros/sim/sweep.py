"""Mission sweeps: many in-process runs on any ``concurrent.futures.Executor`` (no rclpy here).

:func:`run_missions` runs one in-process ``fin_sim`` mission per configuration (a mapping of
``fin_sim`` options, e.g. ``{"design": "gomphosus_varius", "duration": 30}``, plus
``"params": {"fin_plant": {"youngs_modulus": 2.4e8}}`` for node parameters) on an executor — a
local process pool by default; any ``concurrent.futures.Executor`` works, e.g. a Dask
distributed client's ``client.get_executor()`` or Ray's ``ray.util.multiprocessing`` pool
wrapped in an executor, which carry the same sweep beyond one machine with no code change (each
worker needs the package installed). Each result is the run's JSON summary. :func:`sweep_table`
flattens the results into rows of chosen figures, :func:`plot_sweep` draws them against the swept
parameters. ``fin_sim --sweep PARAM=V1,V2,...`` is the command-line front end.
"""

from __future__ import annotations

import csv
import itertools
import json
import math
import os
import tempfile
from collections.abc import Callable, Mapping, Sequence
from concurrent.futures import Executor, ProcessPoolExecutor
from pathlib import Path
from typing import Any

import yaml

from ipmc_fin_ros.errors import ConfigError

#: fin_sim options a sweep may set directly (the rest go through ``NODE:PARAM``).
OPTIONS = {"design": str, "amplitude": float, "frequency": float, "duration": float,
           "step": float, "mission": str}

#: Figures of a run that a sweep table reports (``fin.<side>.<key>`` and ``vehicle.<key>``).
FIGURES = ("fin.left.resonance_hz", "fin.left.locked", "fin.left.locked_at_s",
           "fin.left.flapping_amplitude_rad", "fin.left.drive_amplitude_v",
           "fin.left.mean_thrust_n", "fin.right.resonance_hz", "fin.right.mean_thrust_n",
           "vehicle.final_speed_m_s", "vehicle.distance_m", "vehicle.final_yaw_rad")


def parse_sweep(items: Sequence[str]) -> list[tuple[str, list[Any]]]:
    """Parse ``PARAM=V1,V2,...`` items into ``(param, values)``.

    ``PARAM`` is a fin_sim option (:data:`OPTIONS`) or ``NODE:PARAM`` (``fin_plant``,
    ``fin_drive``, ``vehicle_dynamics``, ``guidance``; the value is set for every such node).

    Raises
    ------
    ConfigError
        On a malformed item, an unknown option or node, or a value of the wrong type.

    Examples
    --------
    >>> parse_sweep(["amplitude=0.03,0.05", "fin_plant:youngs_modulus=2.1e8"])
    [('amplitude', [0.03, 0.05]), ('fin_plant:youngs_modulus', [210000000.0])]
    """
    from ipmc_fin_ros.sim.graph import SCHEMAS

    out = []
    for item in items:
        name, sep, raw = item.partition("=")
        name = name.strip()
        values_txt = [v.strip() for v in raw.split(",") if v.strip()]
        if not sep or not name or not values_txt:
            raise ConfigError("--sweep", f"expected PARAM=V1,V2,..., got {item!r}")
        if ":" in name:
            node, _, param = name.partition(":")
            if node not in SCHEMAS or node == "sim_clock":
                stepped = ", ".join(n for n in SCHEMAS if n != "sim_clock")
                raise ConfigError("--sweep", f"{node!r} is not a stepped node ({stepped})")
            spec = {s.name: s for s in SCHEMAS[node]}.get(param)
            if spec is None:
                raise ConfigError("--sweep", f"{node} has no parameter {param}")
            kind: Callable[[str], Any] = (float if spec.kind is float else int
                                          if spec.kind is int else str)
        elif name in OPTIONS:
            kind = OPTIONS[name]
        else:
            raise ConfigError("--sweep", f"unknown option {name!r}; use one of "
                                         f"{', '.join(OPTIONS)} or NODE:PARAM")
        try:
            values = [kind(v) for v in values_txt]
        except ValueError:
            raise ConfigError("--sweep", f"{name}: cannot read {values_txt} as "
                                         f"{getattr(kind, '__name__', kind)}") from None
        for v in values:
            if isinstance(v, float) and not math.isfinite(v):
                raise ConfigError("--sweep", f"{name}: {v} is not finite")
        out.append((name, values))
    return out


def grid(axes: Sequence[tuple[str, list[Any]]], base: Mapping[str, Any]) -> list[dict[str, Any]]:
    """One configuration per combination of the axes' values, on top of ``base``."""
    configs = []
    for combo in itertools.product(*(values for _, values in axes)):
        cfg: dict[str, Any] = {k: v for k, v in base.items() if k != "params"}
        params: dict[str, dict[str, Any]] = {k: dict(v) for k, v in
                                             (base.get("params") or {}).items()}
        swept = {}
        for (name, _), value in zip(axes, combo):
            swept[name] = value
            if ":" in name:
                node, _, param = name.partition(":")
                params.setdefault(node, {})[param] = value
            else:
                cfg[name] = value
        cfg["params"] = params
        cfg["swept"] = swept
        configs.append(cfg)
    return configs


def run_one(config: Mapping[str, Any]) -> dict[str, Any]:
    """Run one in-process mission for ``config`` and return its summary (picklable).

    Errors come back as ``{"error": "..."}`` so that one bad point does not stop a sweep.
    """
    from ipmc_fin_ros.cli.fin_sim import build_parser, run

    args = build_parser().parse_args([])
    files: list[str] = []
    tmp = None
    try:
        for key, value in config.items():
            if key in ("params", "swept", "params_files"):
                continue
            setattr(args, key.replace("-", "_"), value)
        node_params = config.get("params") or {}
        if node_params:
            tmp = tempfile.NamedTemporaryFile("w", suffix=".yaml", delete=False,
                                              prefix="fin_sweep_")
            yaml.safe_dump({f"/**/{node}": {"ros__parameters": p}
                            for node, p in node_params.items()}, tmp)
            tmp.close()
            files.append(tmp.name)
        args.params = list(config.get("params_files") or []) + files
        args.in_process = True
        args.quiet = True
        args.rtf = 0.0
        summary = run(args)
    except ConfigError as exc:
        summary = {"error": str(exc)}
    finally:
        if tmp is not None:
            os.unlink(tmp.name)
    summary["swept"] = dict(config.get("swept") or {})
    return summary


def run_missions(configs: Sequence[Mapping[str, Any]], executor: Executor | None = None, *,
                 workers: int | None = None,
                 progress: Callable[[int, int], None] | None = None) -> list[dict[str, Any]]:
    """Run one in-process mission per configuration; return the summaries in order.

    Parameters
    ----------
    configs : sequence of mapping
        ``fin_sim`` options per run (see the module docstring).
    executor : concurrent.futures.Executor, optional
        Where the runs go; default a :class:`~concurrent.futures.ProcessPoolExecutor` of
        ``workers`` processes (the number of cores), shut down at the end. An executor passed
        in is left running.
    workers : int, optional
        Size of the default pool.
    progress : callable, optional
        ``progress(done, total)`` after each run.
    """
    own = executor is None
    ex = executor or ProcessPoolExecutor(max_workers=workers or os.cpu_count() or 1)
    try:
        futures = [ex.submit(run_one, dict(c)) for c in configs]
        out: list[dict[str, Any]] = [{} for _ in futures]
        pending = dict(enumerate(futures))
        done = 0
        while pending:
            for i, fut in list(pending.items()):
                if fut.done():
                    out[i] = fut.result()
                    del pending[i]
                    done += 1
                    if progress is not None:
                        progress(done, len(futures))
            if pending:
                import time

                time.sleep(0.05)
        return out
    finally:
        if own:
            ex.shutdown()


def _get(summary: Mapping[str, Any], path: str) -> Any:
    obj: Any = summary
    parts = path.split(".")
    if parts[0] == "fin":
        obj = summary.get("fins", {})
        parts = parts[1:]
    for p in parts:
        if not isinstance(obj, Mapping):
            return None
        obj = obj.get(p)
    return obj


def sweep_table(results: Sequence[Mapping[str, Any]],
                figures: Sequence[str] = FIGURES) -> list[dict[str, Any]]:
    """One row per run: the swept values, then the figures (None where a run had none)."""
    rows = []
    for r in results:
        row: dict[str, Any] = dict(r.get("swept") or {})
        for f in figures:
            row[f] = _get(r, f)
        row["digest"] = r.get("digest")
        row["error"] = r.get("error", "")
        rows.append(row)
    return rows


def write_table(rows: Sequence[Mapping[str, Any]], out_dir: str | Path) -> tuple[Path, Path]:
    """Write ``sweep.csv`` and ``sweep.json`` into ``out_dir``."""
    d = Path(out_dir)
    d.mkdir(parents=True, exist_ok=True)
    keys: list[str] = []
    for r in rows:
        keys += [k for k in r if k not in keys]
    csv_path, json_path = d / "sweep.csv", d / "sweep.json"
    with csv_path.open("w", newline="", encoding="utf-8") as fh:
        w = csv.DictWriter(fh, fieldnames=keys)
        w.writeheader()
        for r in rows:
            w.writerow({k: r.get(k) for k in keys})
    json_path.write_text(json.dumps(list(rows), indent=1, default=float), encoding="utf-8")
    return csv_path, json_path


#: How a figure is shown (the table keeps SI units): key suffix -> (label, scale).
_DISPLAY = {
    "resonance_hz": ("resonance found [Hz]", 1.0),
    "flapping_amplitude_rad": ("flap amplitude [deg]", 180.0 / math.pi),
    "mean_thrust_n": ("mean thrust [uN]", 1e6),
    "final_speed_m_s": ("final speed [mm/s]", 1e3),
    "distance_m": ("distance [m]", 1.0),
    "drive_amplitude_v": ("drive amplitude [V]", 1.0),
    "locked_at_s": ("locked at [s]", 1.0),
    "final_yaw_rad": ("final yaw [deg]", 180.0 / math.pi),
}


def _display(figure: str) -> tuple[str, float]:
    """``(axis label, scale)`` of a figure key (``fin.left.mean_thrust_n`` -> uN)."""
    head, _, key = figure.rpartition(".")
    label, scale = _DISPLAY.get(key, (key.replace("_", " "), 1.0))
    who = head.replace("fin.", "").replace(".", " ")
    return (f"{who}: {label}" if who else label), scale


def plot_sweep(rows: Sequence[Mapping[str, Any]], axes: Sequence[str], path: str | Path,
               figures: Sequence[str] = ("fin.left.resonance_hz",
                                         "fin.left.flapping_amplitude_rad",
                                         "fin.left.mean_thrust_n",
                                         "vehicle.final_speed_m_s")) -> Path:
    """Plot ``figures`` against the first swept parameter (one line per other combination)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    x_name = axes[0]
    others = list(axes[1:])
    fig, axs = plt.subplots(len(figures), 1, figsize=(7, 2.4 * len(figures)), sharex=True)
    axs = list(axs) if len(figures) > 1 else [axs]
    groups: dict[tuple[Any, ...], list[Mapping[str, Any]]] = {}
    for r in rows:
        groups.setdefault(tuple(r.get(o) for o in others), []).append(r)
    numeric_x = all(isinstance(r.get(x_name), (int, float)) for r in rows)
    for key, grp in groups.items():
        label = ", ".join(f"{o}={v}" for o, v in zip(others, key)) or None
        xs = [r.get(x_name) for r in grp]
        for ax, f in zip(axs, figures):
            scale = _display(f)[1]
            ys = [r.get(f) for r in grp]
            ys = [y * scale if isinstance(y, (int, float)) and not isinstance(y, bool) else y
                  for y in ys]
            pts = [(x, y) for x, y in zip(xs, ys) if isinstance(y, (int, float))]
            if not pts:
                continue
            if numeric_x:
                pts.sort()
            ax.plot([str(p[0]) if not numeric_x else p[0] for p in pts], [p[1] for p in pts],
                    "o-", label=label)
    for ax, f in zip(axs, figures):
        ax.set_ylabel(_display(f)[0], fontsize=8)
        ax.grid(True, alpha=0.3)
    axs[-1].set_xlabel(x_name)
    if others:
        axs[0].legend(fontsize=7)
    fig.suptitle(f"fin_sim sweep over {', '.join(axes)}")
    fig.tight_layout()
    p = Path(path)
    fig.savefig(p, dpi=110)
    plt.close(fig)
    return p


def main_sweep(args: Any) -> int:
    """``fin_sim --sweep``: run the grid, write the table and the plot, print a line per run."""
    import sys

    axes = parse_sweep(args.sweep)
    base = {k: getattr(args, k) for k in ("design", "duration", "amplitude", "frequency",
                                          "step", "mission")}
    base["params"] = {}
    configs = grid(axes, base)
    if args.params:
        for c in configs:
            c["params_files"] = list(args.params)

    def show(done: int, total: int) -> None:
        if not args.quiet:
            sys.stderr.write(f"sweep: {done}/{total} runs done\n")

    results = run_missions(configs, workers=args.workers or None, progress=show)
    rows = sweep_table(results)
    csv_path, json_path = write_table(rows, args.sweep_out)
    png = plot_sweep(rows, [a for a, _ in axes], Path(args.sweep_out) / "sweep.png")
    for r in rows:
        swept = ", ".join(f"{k}={r[k]}" for k, _ in axes)
        if r["error"]:
            print(f"{swept}: error: {r['error']}")
        else:
            res, thr = r["fin.left.resonance_hz"], r["fin.left.mean_thrust_n"]
            spd = r["vehicle.final_speed_m_s"]
            print(f"{swept}: resonance {res if res is None else f'{res:.3f}'} Hz, mean thrust "
                  f"{thr if thr is None else f'{thr * 1e6:.3f}'} uN, final speed "
                  f"{spd if spd is None else f'{spd * 1e3:.3f}'} mm/s")
    print(f"table: {csv_path}, {json_path}; plot: {png}")
    return 1 if any(r["error"] for r in rows) else 0


__all__ = ["FIGURES", "OPTIONS", "grid", "main_sweep", "parse_sweep", "plot_sweep",
           "run_missions", "run_one", "sweep_table", "write_table"]
