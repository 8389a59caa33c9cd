"""`tacsim doctor`: versions, the render device SAPIEN uses, the torch device; non-zero if no render device."""

from __future__ import annotations

import json
import sys

KEY_PACKAGES = ("tacsim", "sapien", "pybullet", "torch", "numpy", "opencv-python-headless", "opencv-python",
                "trimesh", "coacd", "gymnasium", "pyarrow", "av", "vector-quantize-pytorch", "diffusers")
LABEL_WIDTH = 25  # the longest package name plus a space: every row of the table lines up


def _working(what: str, quiet: bool) -> None:
    """Say what is being checked while it runs (the render check takes seconds to tens of seconds on a CPU);
    on stderr, so stdout stays the report alone."""
    if not quiet:
        print(f"doctor: {what} ...", file=sys.stderr, flush=True)


def register(sub) -> None:
    p = sub.add_parser("doctor", help="report versions and the render/compute devices")
    p.add_argument("--json", action="store_true", help="print one JSON object instead of a table")
    p.set_defaults(func=run)


def run(args) -> int:
    from assets.versions import package_versions
    from tacsim.render_device import RenderDeviceError, probe_render_device
    _working("reading package versions", args.json)
    report: dict = {"python": sys.version.split()[0], "packages": package_versions(KEY_PACKAGES)}
    code = 0
    try:
        _working("finding the Vulkan render device SAPIEN uses", args.json)
        dev = probe_render_device()
        _working(f"rendering a test picture on {dev.name} (the first picture of a process takes seconds on "
                 "a CPU: shaders and lookup tables are built)", args.json)
        report["render_device"] = {"name": dev.name, "type": dev.kind}
        # A device can be listed yet fail to render: take one tiny picture to be sure.
        import sapien
        scene = sapien.Scene()
        cam = scene.add_camera("doctor", 8, 8, 1.0, 0.01, 10.0)
        scene.update_render()
        cam.take_picture()
        cam.get_picture("Color")
        report["render_device"]["renders"] = True
    except RenderDeviceError as exc:
        report["render_device"] = {"error": str(exc)}
        code = 1
    except Exception as exc:  # rendering failed although a device was listed
        report.setdefault("render_device", {})["error"] = f"render test failed: {exc}"
        code = 1
    _working("asking torch for its device", args.json)
    import torch
    report["torch_device"] = "cuda: " + torch.cuda.get_device_name(0) if torch.cuda.is_available() else "cpu"
    report["torch_threads"] = torch.get_num_threads()
    both_cv = report["packages"]["opencv-python"] and report["packages"]["opencv-python-headless"]
    if both_cv:
        report["warning"] = ("opencv-python and opencv-python-headless are both installed and overwrite each "
                             "other's cv2/ files; run `make install` to keep only the headless wheel")
    if args.json:
        print(json.dumps(report))
    else:
        w = LABEL_WIDTH
        print(f"{'python':<{w}}{report['python']}")
        for k, v in report["packages"].items():
            print(f"{k:<{w}}{v or '-'}")
        rd = report["render_device"]
        if "error" in rd:
            print(f"{'render device':<{w}}NONE: {rd['error']}")
        else:
            print(f"{'render device':<{w}}{rd['name']} [{rd['type']}]")
        print(f"{'torch device':<{w}}{report['torch_device']} ({report['torch_threads']} threads)")
        if "warning" in report:
            print(f"{'warning':<{w}}{report['warning']}")
    return code
