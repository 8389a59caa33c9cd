"""`tacsim press`: press an indenter into a GelSight Mini and write what a researcher looks at."""

from __future__ import annotations


def register(sub) -> None:
    p = sub.add_parser("press", help="press an indenter into a simulated GelSight Mini")
    p.add_argument("--indenter", default="sphere",
                   help="sphere, cylinder, cube, edge, or a mesh file (.obj/.stl/.ply; see --mesh-units)")
    p.add_argument("--depth-mm", type=float, required=True, help="penetration into the gel (mm)")
    p.add_argument("--shear-mm", type=float, nargs=2, default=(0.0, 0.0), metavar=("X", "Y"),
                   help="tangential move after pressing, sensor x (image right) and y (image down), mm")
    p.add_argument("--twist-deg", type=float, default=0.0, help="rotation about the gel normal after pressing")
    p.add_argument("--radius-mm", type=float, default=4.0, help="sphere/cylinder radius, half the cube edge")
    p.add_argument("--mesh-units", choices=("mm", "m"), default="mm", help="units of a mesh indenter file")
    p.add_argument("--sensor", default=None, help="sensor YAML (default: the GelSight Mini shipped with tacsim)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", required=True, help="output folder")
    p.set_defaults(func=run)


def run(args) -> int:
    from tacsim.gelsight.config import resolve_sensor_config
    from tacsim.press import PressConfig, check_out_dir, run_press, write_press_outputs
    check_out_dir(args.out)  # before the press: a refused folder costs nothing
    cfg = PressConfig(indenter=args.indenter, depth_mm=args.depth_mm, shear_mm=tuple(args.shear_mm),
                      twist_deg=args.twist_deg, radius_mm=args.radius_mm, mesh_units=args.mesh_units,
                      seed=args.seed, sensor=resolve_sensor_config(args.sensor))
    result = run_press(cfg)
    paths = write_press_outputs(result, args.out)
    f = result.frame
    print(f"{cfg.indenter}: depth {result.measured_depth_mm:.3f} mm, normal force {f.normal_force_n:.2f} N, "
          f"contact area {result.contact_area_mm2:.2f} mm^2, shear ({f.shear_mm[0]:.3f}, {f.shear_mm[1]:.3f}) mm")
    print(f"wrote {', '.join(p.name for p in paths.values())} to {args.out}")
    return 0
