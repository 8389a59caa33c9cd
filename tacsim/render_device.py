"""Which Vulkan device SAPIEN renders with, and why it might have none.

SAPIEN 3 needs Vulkan. On a machine with a working NVIDIA driver it uses its bundled NVIDIA ICD; on a
CPU-only machine only Mesa's lavapipe >= 24.3 works (Debian bookworm-backports ships 25.x; the
stock 22.3 driver is refused). `make install` sets that up; this module reports the outcome.
"""

from __future__ import annotations

import re
import shutil
import subprocess
from dataclasses import dataclass

INSTALL_FIX = ("run `make install` (as root) to add Debian's bookworm-backports suite and install "
               "mesa-vulkan-drivers >= 24.3 (lavapipe), or install an NVIDIA driver")


class RenderDeviceError(RuntimeError):
    """No Vulkan device that SAPIEN can render with."""


@dataclass(frozen=True)
class RenderDevice:
    name: str          # e.g. "llvmpipe (LLVM 15.0.6, 256 bits)" or "NVIDIA H100 80GB HBM3"
    kind: str          # "cpu (lavapipe)" or "gpu"
    supported: bool


def _mesa_version() -> str | None:
    if not shutil.which("dpkg-query"):
        return None
    out = subprocess.run(["dpkg-query", "-W", "-f=${Version}", "mesa-vulkan-drivers"],
                         capture_output=True, text=True)
    return out.stdout.strip() or None


def probe_render_device() -> RenderDevice:
    """Ask SAPIEN which device it would render with.

    Raises:
        RenderDeviceError: no usable device, with the fix in the message.
    """
    import sapien  # noqa: F401  (imports the renderer)
    try:
        summary = sapien.render.get_device_summary()
    except Exception as exc:  # SAPIEN raises plain RuntimeErrors here
        raise RenderDeviceError(f"SAPIEN found no Vulkan device ({exc}); {INSTALL_FIX}") from None
    devices = []
    for block in re.split(r"\n(?=GPU:)", summary.strip()):
        m = re.match(r"GPU:\s*(.+)", block)
        if not m:
            continue
        supported = re.search(r"Supported:\s*1", block) is not None
        devices.append((m.group(1).strip(), supported))
    usable = [d for d in devices if d[1]]
    if not usable:
        mesa = _mesa_version()
        detail = f" (mesa-vulkan-drivers {mesa} installed)" if mesa else ""
        raise RenderDeviceError(f"no Vulkan device usable by SAPIEN{detail}; {INSTALL_FIX}")
    name = usable[0][0]
    kind = "cpu (lavapipe)" if "llvmpipe" in name.lower() else "gpu"
    return RenderDevice(name=name, kind=kind, supported=True)
