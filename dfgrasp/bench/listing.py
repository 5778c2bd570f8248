"""Text listings for `bench list ...` and `bench assets ...`; each imports what its listing
reads inside it, as the command handlers do (``commands.py``)."""

from __future__ import annotations

import statistics

from collections.abc import Callable

from dfgrasp.types import ProduceInstance


def table(header: list[str], rows: list[list[object]]) -> str:
    """A plain fixed-width text table."""
    cells = [header] + [[_fmt(c) for c in r] for r in rows]
    widths = [max(len(r[i]) for r in cells) for i in range(len(header))]
    lines = ["  ".join(c.ljust(w) for c, w in zip(r, widths)).rstrip() for r in cells]
    lines.insert(1, "  ".join("-" * w for w in widths))
    return "\n".join(lines)


def _fmt(value: object) -> str:
    if value is None:
        return "-"
    if isinstance(value, float):
        return f"{value:.3g}"
    return str(value)


def list_produce() -> str:
    from dfgrasp.produce.catalog import CATEGORIES, catalog

    rows = []
    for cat in CATEGORIES:
        for name in catalog():
            p = catalog().get(name)
            if p.category != cat:
                continue
            dims = "x".join(f"{d * 1000:.0f}" for d in p.dims_m)
            rows.append([cat, name, dims, f"{p.mass_kg.nominal * 1000:.0f}",
                         f"{p.density_kg_m3.nominal:.0f} ({p.density_kind})", p.friction.nominal,
                         p.crush_force_n.nominal, p.shape])
    return table(["category", "produce", "L x W x H mm", "mass g", "density kg/m3", "pad mu",
                  "crush N", "shape"], rows)


def list_models() -> str:
    from dfgrasp.reasoning.models import list_models as models

    rows = [[m.name, ",".join(m.aliases) or None, m.provider, m.model_id or None,
             "yes" if m.vision else "no", "yes" if m.ready else "no", m.reason]
            for m in models()]
    return table(["model", "aliases", "provider", "model id", "images", "ready",
                  "endpoint and key"], rows)


def list_methods() -> str:
    from dfgrasp.methods import METHODS

    rows = [[n, "yes" if m.uses_model else "no", m.default_force_law or "-", m.description]
            for n, m in METHODS.items()]
    return table(["method", "asks an LLM", "default force law", "what it does"], rows)


def list_suites() -> str:
    from dfgrasp.bench.suite import load_suite, suite_names

    rows = []
    for name in suite_names():
        s = load_suite(name)
        # a scans suite runs its manifest's rows, not instances per type
        types, per_type = ("scans", "-") if s.scans else (len(s.produce_types()), s.instances)
        rows.append([name, types, per_type, ",".join(s.models), ",".join(s.methods),
                     s.description])
    return table(["suite", "types", "inst/type", "models", "methods", "description"], rows)


def list_force_laws() -> str:
    from dfgrasp.reasoning.force_laws import FORCE_LAWS

    return table(["force law", "formula"],
                 [[n, getattr(f, "formula", f.__doc__ or "")] for n, f in FORCE_LAWS.items()])


def list_estimators() -> str:
    from dfgrasp.perception import ESTIMATORS

    return "\n".join(ESTIMATORS.names())


def list_detectors() -> str:
    from dfgrasp.perception import DETECTORS

    return "\n".join(DETECTORS.names())


def list_grasp_planners() -> str:
    from dfgrasp.perception.grasp import GRASP_PLANNERS

    return "\n".join(GRASP_PLANNERS.names())


def list_instances() -> str:
    """What the instance store holds, generated and imported, with each safe window."""
    from dfgrasp.env.instances import empty_windows
    from dfgrasp.paths import produce_dir
    from dfgrasp.produce.store import list_instances as stored, load_instance

    instances = [load_instance(d) for d in stored()]
    if not instances:
        return (f"no instances in {produce_dir()}; `bench assets generate` makes them, "
                "`bench assets import` brings a scan in")
    why = {p.instance: p.problem for p in empty_windows(instances)}
    rows = [[i.name, i.produce, i.source, f"{i.volume_m3 * 1e6:.1f}", f"{i.mass_kg * 1000:.1f}",
             i.ref_force_n, i.crush_force_n,
             "not measured" if i.ref_force_n is None and i.name not in why
             else ("empty" if i.name in why else "ok"), why.get(i.name, "")]
            for i in instances]
    imported = sum(i.source == "imported" for i in instances)
    return (table(["instance", "type", "source", "volume cm3", "mass g", "F_min N", "F_crush N",
                   "window", "why empty"], rows)
            + f"\n{len(instances)} instances ({imported} imported) in {produce_dir()}")


LISTINGS: dict[str, Callable[[], str]] = {
    "produce": list_produce, "models": list_models, "methods": list_methods,
    "suites": list_suites, "force-laws": list_force_laws, "estimators": list_estimators,
    "detectors": list_detectors, "instances": list_instances,
    "grasp-planners": list_grasp_planners,
}


def instance_table(instances: list[ProduceInstance]) -> str:
    from dfgrasp.env.reference import coulomb_force

    rows, ratios = [], []
    for inst in instances:
        ref = inst.ref_force_n
        ratio = None if ref is None else ref / coulomb_force(inst.mass_kg, inst.friction)
        if ratio is not None:
            ratios.append(ratio)
        rows.append([inst.name, inst.category, f"{inst.volume_m3 * 1e6:.1f}",
                     f"{inst.mass_kg * 1000:.1f}", inst.friction, ref, ratio, inst.crush_force_n,
                     "empty" if ref is None or ref > inst.crush_force_n else "ok"])
    text = table(["instance", "category", "volume cm3", "mass g", "mu", "F_min N",
                  "F_min/Coulomb", "F_crush N", "window"], rows)
    if len(ratios) > 1:
        near = sum(abs(x - 1) <= 0.1 for x in ratios)
        text += (f"\nF_min / (m g / 2 mu): median {statistics.median(ratios):.2f}, {near} of "
                 f"{len(ratios)} within 10%, range {min(ratios):.2f} to {max(ratios):.2f}")
    return text
