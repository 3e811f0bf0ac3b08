"""``fmu-drill laws``: list the bit-rock laws found (entry-point group fmu_drill.laws)."""

from __future__ import annotations

from .common import print_json


def register(sub) -> None:
    p = sub.add_parser("laws", help="list the bit-rock laws found, with their parameters",
                       description="List the bit-rock laws registered under the entry-point "
                       "group 'fmu_drill.laws' (the built-ins rgd, the default, and "
                       "velocity-weakening, and third-party laws), with their SI parameters "
                       "(unit, range, default) and the BHA parameters every law has.")
    p.add_argument("--json", action="store_true",
                   help="print one JSON list: an object per law (name, summary, origin, "
                   "methods, parameters with unit, min, max, default)")
    p.set_defaults(func=run)


def run(args) -> int:
    from ..physics.laws import laws
    from ..physics.laws.registry import broken

    found = laws()
    bad = broken()
    if args.json:
        print_json([law.describe() for law in found.values()]
                   + [{"name": name, "error": err} for name, err in bad.items()])
        return 0
    w = max((len(n) for n in found), default=0)
    for name, law in found.items():
        params = ", ".join(f"{r.shown} [{r.unit}]" for r in law.parameters.values())
        print(f"{name:<{w}}  {law.summary}  [{law.origin}]")
        print(f"{'':<{w}}  parameters: {params}; methods: {', '.join(law.methods)}")
    for name, err in bad.items():
        print(f"{name:<{w}}  BROKEN plugin, not loaded: {err}")
    return 0
