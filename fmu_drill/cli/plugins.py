"""``fmu-drill plugins``: list the analyzers found (entry-point group fmu_drill.analyzers)."""

from __future__ import annotations

from .common import print_json


def register(sub) -> None:
    p = sub.add_parser("plugins", help="list the analyzer plugins found, one line each",
                       description="List the analyzers registered under the entry-point "
                       "group 'fmu_drill.analyzers' (built-ins and third-party plugins).")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=run)


def run(args) -> int:
    from fmu_drill_analyzers.manager import analyzers, default_manager

    found = analyzers()
    broken = getattr(default_manager(), "broken", {})
    if args.json:
        print_json({name: {"summary": info.summary, "plugin": plugin,
                           "multipliers": info.multipliers, "methods": list(info.methods)}
                    for name, (info, plugin) in found.items()} | {
                        name: {"error": err} for name, err in broken.items()})
        return 0
    w = max((len(n) for n in found), default=0)
    for name, (info, plugin) in found.items():
        print(f"{name:<{w}}  {info.summary}  [{plugin}]")
    for name, err in broken.items():
        print(f"{name:<{w}}  BROKEN plugin, not loaded: {err}")
    return 0
