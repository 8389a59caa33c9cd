"""`tacsim sensor`: fit a calibrated optical model from real ball presses (issue 17)."""

from __future__ import annotations


def register(sub) -> None:
    p = sub.add_parser("sensor", help="GelSight calibration: fit the calibrated optics from ball presses")
    verbs = p.add_subparsers(dest="sensor_command", metavar="VERB")
    c = verbs.add_parser("calibrate", help="fit a calibration (.npz) from a folder of ball presses",
                         description="FRAMES holds background.png (the no-contact frame), the press images and "
                                     "optionally contacts.csv (file,x_px,y_px,radius_px); contacts it does not "
                                     "list are found. Name the result in a sensor YAML as optics.calibration.")
    c.add_argument("--frames", required=True, help="folder of presses (see above)")
    c.add_argument("--ball-radius-mm", type=float, required=True, help="radius of the pressed ball (mm)")
    c.add_argument("--mm-per-px", type=float, required=True, help="scale of the frames (mm per pixel)")
    c.add_argument("--out", required=True, help="calibration file to write (.npz)")
    c.add_argument("--bins", type=int, default=63, help="table bins per slope axis (odd)")
    c.set_defaults(func=run_calibrate)
    e = verbs.add_parser("export-taxim", help="write the taxim package's real GelSight Mini presses as a FRAMES folder")
    e.add_argument("--out", required=True, help="folder to write (new or empty)")
    e.set_defaults(func=run_export)
    p.set_defaults(func=lambda args: (p.print_help(), 2)[1])


def run_calibrate(args) -> int:
    from pathlib import Path

    from tacsim.gelsight.calibration import CalibrationError, fit_calibration, load_calibration, read_press_folder
    out = Path(args.out)
    if out.suffix != ".npz":
        raise ValueError(f"--out {out} must end in .npz (a calibration file)")
    if out.exists():
        try:
            load_calibration(out)  # a re-run may replace its own file, nothing else
        except (CalibrationError, FileNotFoundError):
            raise ValueError(f"--out {out} exists and is not a tacsim calibration; name a new file") from None
    folder = read_press_folder(args.frames)
    cal = fit_calibration(folder.background, folder.presses, folder.centres_px, folder.radii_px,
                          args.ball_radius_mm, args.mm_per_px, bins=args.bins, source=str(Path(args.frames).resolve()))
    out.parent.mkdir(parents=True, exist_ok=True)
    cal.save(out)
    found = sum(folder.found)
    filled = int((cal.table.counts > 0).sum())
    print(f"{len(folder.names)} presses ({found} contacts found, {len(folder.names) - found} given): "
          f"table {cal.table.bins}x{cal.table.bins} ({filled} bins fitted, slopes up to {cal.table.max_slope:.2f}), "
          f"blur {cal.blur_mm:.3f} mm")
    print(f"wrote {out}; use it with `optics: {{calibration: {out}}}` in a sensor YAML")
    return 0


def run_export(args) -> int:
    from tacsim.gelsight.calibration import write_press_folder
    from tacsim.gelsight.real_frames import load_real_presses
    from assets.outputs import check_out_dir
    d = load_real_presses()
    names = [f"press_{i:03d}.png" for i in range(len(d))]
    check_out_dir(args.out, ("background.png", "contacts.csv", *names))
    write_press_folder(args.out, d.background, d.presses, d.centres_px, d.radii_px, names)
    print(f"wrote {len(d)} presses of {d.source} to {args.out} ({d.mm_per_px} mm/px; Taxim's ball: 2.0 mm radius)")
    return 0
