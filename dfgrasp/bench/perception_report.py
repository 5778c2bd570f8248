"""Volume-estimation report: every estimator against the instances' true volumes.

For each instance a tabletop scene is built, settled, observed and perceived; each volume
estimate is compared with the instance's true ``volume_m3``. Per category and estimator the
report gives the paper's MAPE and STD (eq. 5, 6; STD of the absolute percentage errors), the
mean ratio estimate / truth, and for box estimators the occupancy ratio true volume / box
volume: the correction factor the AdjustAgent must infer from the label alone. Written as
CSV (one row per instance and estimator, and the summary) and markdown.
"""

from __future__ import annotations

import csv
from collections import defaultdict
from dataclasses import asdict, dataclass, fields
from pathlib import Path

import numpy as np

from dfgrasp.errors import ConfigError, DfgraspError
from dfgrasp.perception import perceive
from dfgrasp.produce.catalog import catalog, label
from dfgrasp.scoring.volume import ALL, SummaryRow, VolumeRow, summarise
from dfgrasp.sim.camera import Cameras
from dfgrasp.sim.depth_noise import DepthNoise
from dfgrasp.sim.observe import observe
from dfgrasp.sim.scene import Placement, Scene
from dfgrasp.tables import MISSING, Table, pct
from dfgrasp.types import ProduceInstance

@dataclass(frozen=True)
class PerceptionReport:
    rows: tuple[VolumeRow, ...]
    summary: tuple[SummaryRow, ...]
    failures: tuple[tuple[str, str], ...]  # (instance, why perception gave up)
    refused: tuple[tuple[str, str], ...] = ()  # (scan, why it was refused on import)

    def best(self, group: str = ALL) -> SummaryRow:
        """The estimator with the lowest MAPE in ``group``."""
        return min((s for s in self.summary if s.group == group), key=lambda s: s.mape_pct)

    def markdown(self) -> str:
        def cell(v: float | None, fmt: str) -> str:
            return "" if v is None or not np.isfinite(v) else format(v, fmt)

        lines = [
            "| group | estimator | n | MAPE % | STD % | median APE % | est/true | occupancy (min-max) "
            "| box/true box |",
            "|---|---|---|---|---|---|---|---|---|",
        ]
        for s in self.summary:
            occ = "" if s.occupancy_mean is None else (
                f"{s.occupancy_mean:.2f} ({s.occupancy_min:.2f}-{s.occupancy_max:.2f})")
            box = "" if s.box_ratio_min is None else f"{s.box_ratio_min:.2f}-{s.box_ratio_max:.2f}"
            lines.append(f"| {s.group} | {s.estimator} | {s.n} | {cell(s.mape_pct, '.1f')} | "
                         f"{cell(s.std_pct, '.1f')} | {cell(s.median_ape_pct, '.1f')} | "
                         f"{cell(s.mean_ratio, '.2f')} | {occ} | {box} |")
        best = self.best()
        lines.append("")
        lines.append(f"Best over all: {best.estimator}, MAPE {best.mape_pct:.1f}% over {best.n} "
                     "observations.")
        imported = defaultdict(list)  # (instance, estimator): its rows, one per yaw
        for r in self.rows:
            if r.source == "imported":
                imported[(r.instance, r.estimator)].append(r)
        if imported:
            lines += ["", "Imported instances, each estimator (est/true: the mean over the yaws, "
                      "their range in brackets):", "",
                      "| instance | produce | estimator | yaws | true cm^3 | estimate cm^3 | "
                      "est/true |", "|---|---|---|---|---|---|---|"]
            for (name, estimator), rs in imported.items():
                ratios = [r.ratio for r in rs]
                spread = f" ({min(ratios):.2f}-{max(ratios):.2f})" if len(rs) > 1 else ""
                lines.append(f"| {name} (imported) | {rs[0].produce} | {estimator} | {len(rs)} | "
                             f"{rs[0].true_volume_m3 * 1e6:.1f} | "
                             f"{np.mean([r.volume_m3 for r in rs]) * 1e6:.1f} | "
                             f"{np.mean(ratios):.2f}{spread} |")
        for name, why in self.failures:
            lines.append(f"- {name}: no perception ({why})")
        for name, why in self.refused:
            lines.append(f"- {name}: refused on import, not measured ({why})")
        return "\n".join(lines)

    def __str__(self) -> str:
        return self.markdown()


def side_by_side(reports: dict[str, PerceptionReport], group: str = ALL) -> Table:
    """Every estimator of ``reports`` (label -> report) in ``group``: its n, MAPE, STD and median
    APE in each report, side by side (generated instances beside real scans)."""
    cells = {name: {s.estimator: s for s in rep.summary if s.group == group}
             for name, rep in reports.items()}
    estimators = list(dict.fromkeys(e for by_estimator in cells.values() for e in by_estimator))
    columns = ["estimator"]
    for name in reports:
        columns += [f"{name} n", f"{name} MAPE %", f"{name} STD %", f"{name} median APE %"]
    rows = []
    for estimator in estimators:
        row = [estimator]
        for name in reports:
            s = cells[name].get(estimator)
            row += ([str(s.n), pct(s.mape_pct), pct(s.std_pct), pct(s.median_ape_pct)] if s
                    else [MISSING] * 4)
        rows.append(tuple(row))
    return Table(tuple(columns), tuple(rows))


def measure(inst: ProduceInstance, yaw_rad: float, detector: str, depth_noise: DepthNoise | None,
            rng: np.random.Generator, width: int, height: int) -> list[VolumeRow]:
    """Place one instance at the table centre, observe and perceive it, compare every estimate."""
    scene = Scene("tabletop", [Placement(inst, (0.0, 0.0), yaw_rad)])
    scene.settle()
    labels = tuple(label(name) for name in catalog())
    with Cameras(scene, width, height) as cams:
        obs = observe(scene, cams, labels, depth_noise=depth_noise, rng=rng)
    p = perceive(obs, detector=detector)
    true_box = float(np.prod(inst.dims_m))
    rows = []
    for est in p.volumes:
        box = est.box.volume_m3 if est.box is not None else None
        rows.append(VolumeRow(
            instance=inst.name, produce=inst.produce, category=inst.category,
            source=inst.source, estimator=est.estimator, true_volume_m3=inst.volume_m3, volume_m3=est.volume_m3,
            ratio=est.volume_m3 / inst.volume_m3,
            occupancy=None if box is None else inst.volume_m3 / box,
            box_to_true_box=None if box is None else box / true_box,
            yaw_deg=float(np.degrees(yaw_rad)),
        ))
    return rows


def _write_csv(path: Path, rows: list, kind: type) -> None:
    with path.open("w", newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=[f.name for f in fields(kind)])
        writer.writeheader()
        writer.writerows(asdict(r) for r in rows)


def perception_report(instances: list[ProduceInstance], out_dir: Path, detector: str = "segmentation",
                      depth_noise: DepthNoise | None = None, seed: int = 0, width: int = 640,
                      height: int = 480, refused: tuple[tuple[str, str], ...] = (),
                      yaws: int = 1) -> PerceptionReport:
    """Measure every estimator on ``instances`` and write the report into ``out_dir``.

    Each instance rests at the table centre at ``yaws`` yaws drawn from ``seed``, one
    observation each (more yaws keep the fewer's and add to them); the same seed gives the
    same report. An observation perception gives up on is listed, not counted; so are the
    ``refused`` scans (name, reason) of a suite's manifest, which could not be imported.
    """
    if isinstance(yaws, bool) or not isinstance(yaws, int) or yaws < 1:
        raise ConfigError(f"yaws must be a whole number >= 1 (observations per instance), got "
                          f"{yaws!r}")
    drawn = np.random.default_rng(seed).uniform(0, 2 * np.pi, (yaws, len(instances))).T
    noise_rng = np.random.default_rng([seed, 1])  # apart, so noise on or off keeps the poses
    rows: list[VolumeRow] = []
    failures: list[tuple[str, str]] = []
    for inst, its_yaws in zip(instances, drawn):
        for yaw in its_yaws.tolist():
            try:
                rows.extend(measure(inst, yaw, detector, depth_noise, noise_rng, width, height))
            except DfgraspError as exc:
                shown = inst.name if yaws == 1 else f"{inst.name} at yaw {np.degrees(yaw):.0f} deg"
                failures.append((shown, f"{type(exc).__name__}: {exc}"))
    summary = summarise(rows)
    report = PerceptionReport(tuple(rows), tuple(summary), tuple(failures), tuple(refused))
    out_dir.mkdir(parents=True, exist_ok=True)
    _write_csv(out_dir / "perception_volumes.csv", rows, VolumeRow)
    _write_csv(out_dir / "perception_summary.csv", summary, SummaryRow)
    (out_dir / "perception_report.md").write_text(
        f"# Volume estimation ({detector} detector, depth noise "
        f"{'on' if depth_noise else 'off'}, {len(instances)} instances, {yaws} yaw"
        f"{'s' * (yaws > 1)} each)\n\n{report.markdown()}\n")
    return report
