"""Figures of campaign results: pass rate against a swept value per controller, with a
Wilson interval over the seeds, and a heatmap of a table (tools/table1.py, terrain_sweep.py).

Both take flat rows (``lddaemon.harness.campaign.flat_row`` plus the tool's verdict in
``passed``) and write a PNG (matplotlib, the Agg backend: no display needed).
"""

from __future__ import annotations

import math
from collections import defaultdict
from collections.abc import Callable, Sequence
from pathlib import Path

#: z of a two-sided 95 % interval.
Z_95 = 1.959963984540054


def wilson_interval(k: int, n: int, z: float = Z_95) -> tuple[float, float]:
    """Wilson score interval (lower, upper) of a pass rate of ``k`` in ``n`` trials.

    Unlike the normal approximation it stays within [0, 1] and is not empty at k = 0 or
    k = n (5 of 5 is not certainty: lower 0.57). (0, 1) for n = 0."""
    if n <= 0:
        return 0.0, 1.0
    p = k / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z / (1 + z * z / n) * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n))
    # At k = 0 or n the exact bound is 0 or 1; the formula gives it up to rounding.
    return (0.0 if k == 0 else max(0.0, centre - half)), (1.0 if k == n else min(1.0, centre + half))


def mcnemar_p(won: int, lost: int) -> float:
    """Exact two-sided McNemar p of paired pass/fail results: ``won`` pairs pass only in the
    second run of the pair, ``lost`` only in the first. The chance of a split at least this
    uneven if each changed pair were as likely to go either way (no effect): 2 P(X <=
    min(won, lost)), X ~ Binomial(won + lost, 1/2), at most 1; 1 with no changed pair."""
    n = won + lost
    if n == 0:
        return 1.0
    tail = sum(math.comb(n, i) for i in range(min(won, lost) + 1)) / 2.0 ** n
    return min(1.0, 2.0 * tail)


def pass_counts(rows: Sequence[dict], x_key: str, group_key: str = "controller") -> dict:
    """{group: {x: (passes, runs)}} over rows with a numeric ``x_key``; rows with an
    ``error`` (no result) are left out."""
    out: dict = defaultdict(lambda: defaultdict(lambda: [0, 0]))
    for r in rows:
        x = r.get(x_key)
        if r.get("error") or not isinstance(x, int | float):
            continue
        c = out[r[group_key]][float(x)]
        c[0] += bool(r.get("passed"))
        c[1] += 1
    return {g: {x: tuple(c) for x, c in sorted(d.items())} for g, d in out.items()}


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def plot_pass_rate(rows: Sequence[dict], path: Path, x_key: str, *, groups: Sequence[str] | None = None,
                   group_key: str = "controller", panel_of: Callable[[str], str] | None = None,
                   title: str = "", xlabel: str = "") -> Path:
    """Pass rate against ``x_key``, one line per group, with error bars of its Wilson 95 %
    interval over the runs of each point; groups are offset a little along x so that equal
    rates stay readable. ``panel_of(group)`` splits the groups into side-by-side panels (e.g.
    by gain: HG, MG, LG), one panel without it."""
    plt = _pyplot()
    counts = pass_counts(rows, x_key, group_key)
    groups = [g for g in (groups or sorted(counts)) if g in counts]
    panels: dict[str, list[str]] = {}
    for g in groups:
        panels.setdefault(panel_of(g) if panel_of else "", []).append(g)
    xs_all = sorted({x for g in groups for x in counts[g]})
    step = min((b - a for a, b in zip(xs_all, xs_all[1:], strict=False)), default=1.0)
    fig, axes = plt.subplots(1, len(panels), figsize=(3.6 * len(panels) + 1.5, 4.6), dpi=110, sharey=True,
                             squeeze=False)
    cmap = plt.get_cmap("tab10")
    for ax, (panel, members) in zip(axes[0], panels.items(), strict=True):
        for i, g in enumerate(members):
            xs = list(counts[g])
            ks, ns = zip(*(counts[g][x] for x in xs), strict=True)
            rate = [k / n for k, n in zip(ks, ns, strict=True)]
            lo, hi = zip(*(wilson_interval(k, n) for k, n in zip(ks, ns, strict=True)), strict=True)
            dx = (i - (len(members) - 1) / 2) * 0.08 * step
            ax.errorbar([x + dx for x in xs], rate,
                        yerr=[[r - a for r, a in zip(rate, lo, strict=True)],
                              [b - r for r, b in zip(rate, hi, strict=True)]],
                        marker="o", ms=4, capsize=3, lw=1.4, color=cmap(groups.index(g) % cmap.N), label=g)
        ax.set_ylim(-0.03, 1.03)
        ax.set_xticks(xs_all)
        ax.set_xlabel(xlabel or x_key)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8, loc="best")
        if panel:
            ax.set_title(panel, fontsize=10)
    axes[0][0].set_ylabel("pass rate")
    ns_all = sorted({n for g in groups for (_, n) in counts[g].values()})
    fig.suptitle((title + "\n" if title else "") + f"runs per point: {', '.join(map(str, ns_all))}; "
                 "bars: Wilson 95 % interval over the runs", fontsize=10)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path)
    plt.close(fig)
    return path


def plot_heatmap(rows: Sequence[dict], path: Path, row_key: str, row_values: Sequence, col_values: Sequence,
                 *, col_key: str = "controller", cell_text: Callable[[list[dict]], str] | None = None,
                 title: str = "", row_label: Callable[[object], str] = str, row_axis: str = "") -> Path:
    """A table as a heatmap: a figure row per value of ``row_key`` in ``row_values`` (e.g.
    heights), a column per value of ``col_key`` in ``col_values`` (e.g. controllers); colour:
    the cell's pass rate; text: ``cell_text(its runs)`` (default "k/n"). Cells without runs
    stay blank; rows with an ``error`` (no result) are left out."""
    import numpy as np

    plt = _pyplot()
    cells: dict = defaultdict(list)
    for r in rows:
        if not r.get("error"):
            cells[(r.get(row_key), r.get(col_key))].append(r)
    cell_text = cell_text or (lambda rs: f"{sum(bool(r.get('passed')) for r in rs)}/{len(rs)}")
    rate = np.full((len(row_values), len(col_values)), np.nan)
    fig, ax = plt.subplots(figsize=(max(7.0, 1.6 + 0.75 * len(col_values)), 1.6 + 0.42 * len(row_values)),
                           dpi=110)
    for i, rv in enumerate(row_values):
        for j, cv in enumerate(col_values):
            rs = cells.get((rv, cv))
            if rs:
                rate[i, j] = sum(bool(r.get("passed")) for r in rs) / len(rs)
                ax.text(j, i, cell_text(rs), ha="center", va="center", fontsize=8,
                        color="black" if 0.2 < rate[i, j] < 0.85 else "white")
    im = ax.imshow(np.ma.masked_invalid(rate), cmap="RdYlGn", vmin=0.0, vmax=1.0, aspect="auto")
    ax.set_xticks(range(len(col_values)), col_values, rotation=45, ha="right", fontsize=8)
    ax.set_yticks(range(len(row_values)), [row_label(v) for v in row_values], fontsize=8)
    ax.set_ylabel(row_axis or row_key)
    ax.set_title(title, fontsize=9)
    fig.colorbar(im, ax=ax, label="pass rate", fraction=0.04)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path)
    plt.close(fig)
    return path
