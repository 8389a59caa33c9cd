"""`tacsim demo`: the main job on an embedded default (what `make demo` runs).

At this stage: press each built-in indenter into the GelSight Mini and write its contact sheet, plus
one overview picture. Later stages extend it to the data factory.
"""

from __future__ import annotations

DEMO_PRESSES = (
    ("sphere", dict(depth_mm=1.0, radius_mm=4.0)),
    # The README's contact sheet: `tacsim press --indenter sphere --depth-mm 1 --shear-mm 0.4 0`.
    ("sphere_shear", dict(indenter="sphere", depth_mm=1.0, radius_mm=4.0, shear_mm=(0.4, 0.0))),
    ("cylinder_twist", dict(indenter="cylinder", depth_mm=0.6, radius_mm=3.0, twist_deg=6.0)),
    ("cube", dict(depth_mm=0.4, radius_mm=3.0)),
    ("edge", dict(depth_mm=0.6, radius_mm=3.0)),
)


def demo_configs() -> list:
    """(name, PressConfig) of every demo press, on the run's default sensor (the shipped YAML,
    calibrated optics: what the envs, `tacsim press` and `PressConfig()` use), resolved once."""
    from tacsim.gelsight.config import resolve_sensor_config
    from tacsim.press import PressConfig
    sensor = resolve_sensor_config()
    return [(name, PressConfig(**{"indenter": name, **kw, "sensor": sensor})) for name, kw in DEMO_PRESSES]


def register(sub) -> None:
    p = sub.add_parser("demo", help="run the embedded default job and say where its output is")
    p.add_argument("--out", default="out/demo")
    p.set_defaults(func=run)


def run(args) -> int:
    from pathlib import Path

    import cv2
    import numpy as np
    from tqdm import tqdm

    from tacsim.press import PRESS_FILES, check_out_dir, run_press, write_press_outputs
    out = Path(args.out)
    check_out_dir(out, allowed=(*(name for name, _ in DEMO_PRESSES), "overview.png"))
    for name, _ in DEMO_PRESSES:
        check_out_dir(out / name, PRESS_FILES)
    tiles = []
    for name, cfg in tqdm(demo_configs(), desc="pressing indenters", unit="press"):
        result = run_press(cfg)
        write_press_outputs(result, out / name)
        img = result.frame.image.copy()
        cv2.putText(img, name, (6, 18), cv2.FONT_HERSHEY_SIMPLEX, 0.55, (255, 255, 255), 1, cv2.LINE_AA)
        tiles.append(img)
    overview = np.concatenate(tiles, axis=1)
    cv2.imwrite(str(out / "overview.png"), overview[..., ::-1])
    print(f"demo output: {out.resolve()} (overview.png, and one folder per press with contact_sheet.png)")
    return 0
