"""`cosim report DIR`: DIR/report.md (per group and metric n, mean, std, 95 % CI; paired
differences) and one box plot per metric, DIR/<metric>.png (matplotlib, Agg)."""
from __future__ import annotations

import math
from pathlib import Path

from cosim.campaign import stats


def _f(x: float) -> str:
    return "" if x is None or (isinstance(x, float) and math.isnan(x)) else f"{x:.4g}"


def write_report(folder: Path, plots: bool = True) -> Path:
    folder = Path(folder)
    table = stats.read_manifest(folder)
    by_group = stats.groups(table)
    lines = [f"# Campaign report: {folder.name}", "",
             f"{len(table.rows)} completed runs in {len(by_group)} group(s). Mean, sample "
             f"standard deviation and a bootstrap {stats.CONFIDENCE:.0%} confidence interval of "
             f"the mean (BCa, {stats.RESAMPLES} resamples, seeded).", ""]
    shown = []
    for m in table.metrics:
        rows = [(g, stats.summarize(stats.values(rs, m))) for g, rs in by_group.items()]
        if not any(s.n for _, s in rows):
            continue                     # a metric no run has (e.g. an empty time window)
        shown.append(m)
        lines += [f"## {m}", "", "| group | n | mean | std | 95 % CI |", "|---|---:|---:|---:|---|"]
        for g, s in rows:
            ci = f"[{_f(s.low)}, {_f(s.high)}]" if not math.isnan(s.low) else ""
            lines.append(f"| {g} | {s.n} | {_f(s.mean)} | {_f(s.std)} | {ci} |")
        if plots:
            lines += ["", f"![{m}]({m}.png)"]
        lines.append("")
    pairs = stats.paired_differences(table)
    if pairs:
        lines += ["## Paired differences (first - second, same seeds)", "",
                  "| first | second | varied | metric | n | mean | 95 % CI |",
                  "|---|---|---|---|---:|---:|---|"]
        for p in pairs:
            s = p.summary
            ci = f"[{_f(s.low)}, {_f(s.high)}]" if not math.isnan(s.low) else ""
            lines.append(f"| {p.first} | {p.second} | {p.where} | {p.metric} | {s.n} | "
                         f"{_f(s.mean)} | {ci} |")
        lines.append("")
    if plots:
        _box_plots(folder, table, by_group, shown)
    path = folder / "report.md"
    path.write_text("\n".join(lines))
    return path


def _box_plots(folder: Path, table, by_group: dict, metrics: list[str]) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    for m in metrics:
        data = [(g, stats.values(rs, m)) for g, rs in by_group.items()]
        data = [(g, v) for g, v in data if v.size]
        fig, ax = plt.subplots(figsize=(max(4.0, 1.2 * len(data) + 2), 3.6),
                               constrained_layout=True)
        ax.boxplot([v for _, v in data])
        ax.set_xticks(range(1, len(data) + 1), [g for g, _ in data], rotation=20, ha="right",
                      fontsize=8)
        ax.set_title(m)
        ax.grid(alpha=0.3, axis="y")
        fig.savefig(folder / f"{m}.png", dpi=100)
        plt.close(fig)
