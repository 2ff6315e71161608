"""Tables and per-map figures of the baselines sweeps, in the style of the field's
published comparisons (average and worst idleness against k).

``python -m mjpatrol.graph.report results/baselines_psim results/baselines_psim_grid
--death results/baselines_psim_death [--fig-dir docs/figures] [--md PATH]`` reads the
sweeps' ``results.jsonl`` (a later sweep's cell replaces an earlier one's: the grid sweep
supplies ``stp-grid``) and writes a Markdown table per map (mean over the start-position
seeds) and one PNG per map.
"""

from __future__ import annotations

import argparse
import json
from collections import defaultdict
from pathlib import Path

import numpy as np

ORDER = ("rr", "cr", "hcr", "hpcc", "gbs", "sebs", "cbls", "dtag", "dtap", "msp", "cgg", "stp",
         "stp-b", "stp-grid")


def load_rows(path: Path) -> list[dict]:
    rows = []
    for line in (path / "results.jsonl").read_text().splitlines():
        if not line.strip():
            continue
        r = json.loads(line)
        if r.get("status") != "ok":
            continue
        rows.append({**r["params"], **r["metrics"], "seed": r["seed"]})
    return rows


def cell_means(rows: list[dict], keys: tuple[str, ...]) -> dict:
    """(map, strategy, k) -> {key: (mean, n)} over seeds, ignoring missing values."""
    acc: dict = defaultdict(lambda: defaultdict(list))
    for r in rows:
        for key in keys:
            v = r.get(key)
            if v is not None:
                acc[(r["map"], r["strategy"], r["k"])][key].append(float(v))
    return {c: {key: (float(np.mean(v)), len(v)) for key, v in d.items()}
            for c, d in acc.items()}


def _fmt(x: float | None) -> str:
    if x is None:
        return "–"
    return f"{x:.0f}" if abs(x) >= 100 else f"{x:.3g}"


def table(means: dict, map_name: str, key: str, ks: list[int]) -> str:
    strategies = [s for s in ORDER if any((map_name, s, k) in means for k in ks)]
    out = [f"| {key} | " + " | ".join(f"k={k}" for k in ks) + " |",
           "| --- |" + " --- |" * len(ks)]
    for s in strategies:
        vals = [means.get((map_name, s, k), {}).get(key, (None, 0))[0] for k in ks]
        out.append(f"| {s} | " + " | ".join(_fmt(v) for v in vals) + " |")
    return "\n".join(out)


def stands(means: dict, maps: list[str], ks: list[int]) -> str:
    """Where STP stands: its worst idleness against the best other graph strategy and
    against CGG, and its ratio to the one-cycle bound, per map and k."""
    out = ["### Where STP stands (worst idleness, mean over start draws)\n",
           "| map | k | stp (s) | stp / cycle bound | best other (s) | stp / best other "
           "| cgg (s) | stp / cgg | best time-avg idleness (stp's) |",
           "| --- | ---: | ---: | ---: | --- | ---: | ---: | ---: | --- |"]
    for m in maps:
        for k in ks:
            st = means.get((m, "stp", k))
            if not st or "idleness_max" not in st:
                continue
            others = [(d["idleness_max"][0], s) for (mm, s, kk), d in means.items()
                      if mm == m and kk == k and s not in ("stp", "stp-grid")
                      and "idleness_max" in d]
            best, who = min(others) if others else (None, "–")
            cgg = means.get((m, "cgg", k), {}).get("idleness_max", (None, 0))[0]
            avg = [(d["idleness_time_avg"][0], s) for (mm, s, kk), d in means.items()
                   if mm == m and kk == k and "idleness_time_avg" in d and s != "stp-grid"]
            a, aw = min(avg)
            sa = st.get("idleness_time_avg", (float("nan"), 0))[0]
            v = st["idleness_max"][0]
            cb = st["cycle_bound"][0]
            out.append(f"| {m} | {k} | {_fmt(v)} | {v / cb:.3f} | {who} {_fmt(best)} | "
                       f"{v / best:.2f} | {_fmt(cgg)} | {v / cgg:.2f} | {aw} {_fmt(a)} "
                       f"({_fmt(sa)}) |")
    return "\n".join(out) + "\n"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("sweeps", nargs="+", type=Path)
    ap.add_argument("--death", type=Path, default=None, help="the death sweep")
    ap.add_argument("--fig-dir", type=Path, default=Path("docs/figures"))
    ap.add_argument("--md", type=Path, default=None, help="write the tables here")
    args = ap.parse_args(argv)
    from ..plots.graph import plot_baselines

    text = []
    keys = ("idleness_avg", "idleness_time_avg", "idleness_max", "cycle_bound", "lower_bound",
            "max_over_cycle_bound", "interference", "idleness_time_max",
            "vertex_cell_offset_max")
    means: dict = {}
    for sweep in args.sweeps:
        cells = cell_means(load_rows(sweep), keys)
        if sweep != args.sweeps[0]:
            strategies = {s for _, s, _ in cells}
            means = {c: v for c, v in means.items() if c[1] not in strategies}
        means.update(cells)
    maps = sorted({m for m, _, _ in means})
    ks = sorted({k for _, _, k in means})
    args.fig_dir.mkdir(parents=True, exist_ok=True)
    for m in maps:
        text.append(f"### {m}\n")
        cb = [means.get((m, "stp", k), {}).get("cycle_bound", (None, 0))[0] for k in ks]
        lb = [means.get((m, "stp", k), {}).get("lower_bound", (None, 0))[0] for k in ks]
        text.append("bounds on the worst idleness (s): one common cycle " +
                    ", ".join(f"k={k}: {_fmt(c)}" for k, c in zip(ks, cb)) +
                    "; any strategy " + ", ".join(f"k={k}: {_fmt(c)}" for k, c in zip(ks, lb))
                    + "\n")
        for key in ("idleness_avg", "idleness_time_avg", "idleness_max", "interference"):
            text.append(table(means, m, key, ks) + "\n")
        rows = [{"strategy": s, "k": k, "cycle_bound": d["cycle_bound"][0],
                 **{key: d[key][0] if key in d else None
                    for key in ("idleness_avg", "idleness_time_avg", "idleness_max")}}
                for (mm, s, k), d in means.items() if mm == m]
        fig = plot_baselines(rows, m, args.fig_dir / f"baselines_{m}.png")
        text.append(f"![{m}](figures/{fig.name})\n")
    text.append(stands(means, maps, ks))
    if args.death is not None:
        drows = load_rows(args.death)
        dkeys = ("idleness_time_max_after", "time_max_over_cycle_bound_after",
                 "n_unrevisited_after", "cycle_bound_after")
        dm = cell_means(drows, dkeys)
        dks = sorted({k for _, _, k in dm})
        text.append("### After one death (worst instantaneous idleness / one-cycle bound of "
                    "the survivors)\n")
        for m in sorted({m for m, _, _ in dm}):
            text.append(f"#### {m}\n")
            text.append(table(dm, m, "time_max_over_cycle_bound_after", dks) + "\n")
    md = "\n".join(text)
    if args.md:
        args.md.write_text(md)
    else:
        print(md)
    return 0


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
