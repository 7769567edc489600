"""``handroid model``: show the robot spec, check the MuJoCo models, regenerate the MJCF files."""

from __future__ import annotations

import argparse
import sys
import time

from handroid_data.spec import SPEC


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the ``handroid model`` (info / check / export) options to ``parser`` and set its ``run``.

    Args:
        parser: the subcommand's parser (from :func:`handroid_data.cli.build_parser`).
    """
    sub = parser.add_subparsers(dest="model_command", metavar="ACTION", required=True)
    info = sub.add_parser("info", help="print the joint table of an embodiment")
    info.add_argument("--embodiment", choices=sorted(SPEC.embodiments), default="humanoid")
    info.add_argument("--json", action="store_true", help="print the whole spec as JSON")
    info.set_defaults(run=_info)
    check = sub.add_parser("check", help="run the physical checks; exit 0 only if all hold")
    check.add_argument("--only", nargs="*", metavar="CHECK", help="names of checks to run (default: all)")
    check.set_defaults(run=_check)
    export = sub.add_parser("export", help="rebuild the scenes from the spec and write assets/mjcf/*.xml")
    export.set_defaults(run=_export)


def _info(args: argparse.Namespace) -> int:
    if args.json:
        print(SPEC.to_json())
        return 0
    emb = SPEC.embodiment(args.embodiment)
    active = set(emb.active)
    print(
        f"Handroid spec {SPEC.version}, embodiment {emb.name}: {len(emb.active)} active, {len(emb.held)} held"
    )
    header = (
        f"{'#':>2}  {'name':<13} {'mod':<4} {'type':<9} {'actuator':<14} "
        f"{'lower':>7} {'upper':>7} {'default':>8}  role"
    )
    print(header)
    print("-" * len(header))
    for j in SPEC.joints:
        unit = "m" if j.type == "prismatic" else "rad"
        role = j.roles[emb.name] + ("" if j.name in active else "  [held]")
        print(
            f"{j.number:>2}  {j.name:<13} {j.module:<4} {j.type:<9} {j.actuator:<14} "
            f"{j.lower:>7.3f} {j.upper:>7.3f} {j.default[emb.name]:>8.3f}  {role} ({unit})"
        )
    return 0


def _check(args: argparse.Namespace) -> int:
    from envs.checks import CHECKS

    names = args.only or list(CHECKS)
    unknown = [n for n in names if n not in CHECKS]
    if unknown:
        print(f"--only: unknown check(s) {unknown}; expected some of {list(CHECKS)}", file=sys.stderr)
        return 2
    results = []
    start = time.perf_counter()
    for name in names:
        for r in CHECKS[name]():
            print(r.row(), flush=True)
            results.append(r)
    failed = [r for r in results if not r.passed]
    print(f"{len(results) - len(failed)} passed, {len(failed)} failed ({time.perf_counter() - start:.1f} s)")
    return 0 if not failed else 1


def _export(args: argparse.Namespace) -> int:
    from envs.scenes import export_scenes

    for path in export_scenes():
        print(f"wrote {path}")
    return 0
