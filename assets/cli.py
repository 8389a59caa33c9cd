"""``tacsim assets``: build, list, show and add assets.

    tacsim assets build [NAME ...] [--force] [--set KEY=VALUE ...] [--cache-dir DIR]
    tacsim assets list [--cache-dir DIR]
    tacsim assets show NAME --out FILE.png [--cache-dir DIR]
    tacsim assets add PATH --name NAME [--units m|cm|mm|in] [--mass-g G] [--threshold T]
                      [--max-hulls N] [--remesh] [--force] [--cache-dir DIR]
"""

from __future__ import annotations

import argparse
import sys


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser("assets", help="build, list, show and add object meshes",
                                   description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="assets_command", metavar="VERB")
    parser.set_defaults(func=lambda args: (parser.print_help(), 2)[1])

    def common(p: argparse.ArgumentParser) -> None:
        p.add_argument("--cache-dir", default=None,
                       help="asset cache (default: $TACSIM_CACHE_DIR/assets or ~/.cache/tacsim/assets)")

    b = sub.add_parser("build", help="generate, check, decompose and cache assets")
    b.add_argument("names", nargs="*", metavar="NAME", help="assets to build (default: all generated ones)")
    b.add_argument("--force", action="store_true", help="rebuild even when the cache entry is valid")
    b.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="override a parameter of the named assets (repeatable), e.g. clearance_mm=0.3")
    common(b)
    b.set_defaults(func=_build)

    ls = sub.add_parser("list", help="name, dimensions, hull count and cache state of every asset")
    common(ls)
    ls.set_defaults(func=_list)

    sh = sub.add_parser("show", help="render the visual mesh beside its convex parts to a PNG")
    sh.add_argument("name", metavar="NAME")
    sh.add_argument("--out", required=True, metavar="FILE.png", help="the picture: new, or one tacsim wrote")
    sh.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    common(sh)
    sh.set_defaults(func=_show)

    ad = sub.add_parser("add", help="decompose a mesh of your own and cache it under a name")
    ad.add_argument("path", metavar="PATH")
    ad.add_argument("--name", required=True, help="the name to cache it under (then usable like a shipped asset)")
    ad.add_argument("--units", default="m", choices=["m", "cm", "mm", "in"], help="units of the file's coordinates")
    ad.add_argument("--mass-g", type=float, default=100.0)
    ad.add_argument("--threshold", type=float, default=0.05, help="CoACD concavity threshold")
    ad.add_argument("--max-hulls", type=int, default=16, help="CoACD's cap on the part count")
    ad.add_argument("--remesh", action="store_true",
                    help="if the mesh is still open after repair, let CoACD rebuild a manifold")
    ad.add_argument("--force", action="store_true")
    common(ad)
    ad.set_defaults(func=_add)


def _overrides(items: list[str]) -> dict[str, str]:
    out = {}
    for item in items:
        key, sep, value = item.partition("=")
        if not sep or not key:
            raise ValueError(f"--set {item!r}: expected KEY=VALUE")
        out[key.strip()] = value.strip()
    return out


def _params_for(name: str, overrides: dict[str, str], cache_dir):
    from .registry import resolve
    from .spec import params_from_overrides

    spec, params = resolve(name, None, cache_dir)
    if overrides:
        params = params_from_overrides(spec.params_cls, overrides)
    return params


def _build(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from .api import build_asset
    from .registry import ASSETS

    overrides = _overrides(args.set)
    if overrides and not args.names:
        raise ValueError("--set needs the asset names it applies to (e.g. `build plug plug_socket --set clearance_mm=0.3`)")
    names = args.names or list(ASSETS)
    params = {n: _params_for(n, overrides, args.cache_dir) for n in names}  # validate all first
    bar = tqdm(names, unit="asset", file=sys.stderr, dynamic_ncols=True)
    rows = []
    for name in bar:
        bar.set_description(name)
        built = build_asset(name, params[name], cache_dir=args.cache_dir, force=args.force,
                            progress=lambda stage, n=name: bar.set_postfix_str(stage))
        state = "cached" if built.cache_hit else ("rebuilt" if built.rebuilt_reason else "built")
        rows.append((name, state, built.seconds, built.hull_count, str(built.directory)))
    bar.close()
    for name, state, secs, hulls, path in rows:
        print(f"{name:20s} {state:8s} {secs:7.2f} s  {hulls:3d} hulls  {path}")
    return 0


def _list(args: argparse.Namespace) -> int:
    from .api import list_assets

    rows = list_assets(args.cache_dir)
    print(f"{'name':20s} {'size x*y*z (mm)':24s} {'hulls':>6s}  state")
    for r in rows:
        size = " x ".join(f"{v:.1f}" for v in r.extents_mm)
        print(f"{r.name:20s} {size:24s} {r.hulls:>6s}  {r.state}")
    return 0


def _show(args: argparse.Namespace) -> int:
    from assets.outputs import check_out_file

    from .api import build_asset
    from .show import render_png

    check_out_file(args.out, (".png",))  # before the build: a refused name costs nothing
    params = _params_for(args.name, _overrides(args.set), args.cache_dir)
    built = build_asset(args.name, params, cache_dir=args.cache_dir,
                        progress=lambda stage: print(f"{args.name}: {stage}", file=sys.stderr))
    out = render_png(built, args.out)
    print(out)
    return 0


def _add(args: argparse.Namespace) -> int:
    from .api import add_user_asset

    built = add_user_asset(args.path, args.name, args.cache_dir, units=args.units, mass_g=args.mass_g,
                           coacd_threshold=args.threshold, coacd_max_hulls=args.max_hulls,
                           remesh=args.remesh, force=args.force,
                           progress=lambda stage: print(f"{args.name}: {stage}", file=sys.stderr))
    repairs = built.facts.get("repairs") or []
    for r in repairs:
        print(f"repaired: {r}", file=sys.stderr)
    print(f"{built.name}: {built.hull_count} hulls, {built.urdf}")
    return 0
