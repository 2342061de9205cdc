"""Make the images under docs/ that the README shows (not part of CI).

    MUJOCO_GL=osmesa python docs/make_images.py [--only renders,plots,viewer]

- docs/models/NAME.png: an offscreen MuJoCo render of each bundled model at its initial
  pose, from its camera "side" (needs an offscreen GL: `MUJOCO_GL=osmesa` with Debian's
  libosmesa6, or `egl`).
- docs/plot-pass.png, docs/plot-fail.png: the PNG `sim-validate run` writes, for the
  bundled cylinder crank and for a copy whose loop closure is left at MuJoCo's default
  softness (it fails dynamics).
- docs/viewer-NAME.png: the recording of NAME in rerun's web viewer as a person sees it:
  `rerun --serve-web --bind 127.0.0.1` on free ports, headless Chromium with software
  WebGL at 1600x1000, a screenshot over the DevTools protocol once the plots have filled
  in (15-30 s under software rendering). Needs /usr/bin/chromium and the `websockets`
  package (install it in a separate environment and put it on PYTHONPATH; the project
  does not depend on it).
"""

from __future__ import annotations

import argparse
import asyncio
import base64
import contextlib
import json
import os
import re
import shutil
import socket
import subprocess
import sys
import tempfile
import time
import urllib.request
from collections.abc import Iterator
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
DOCS = ROOT / "docs"
RERUN = Path(sys.executable).parent / "rerun"
CHROMIUM = "/usr/bin/chromium"
SIZE = (1600, 1000)  # [px] the viewer window
RENDER = (960, 640)  # [px] the model renders
SETTLE = 35.0  # [s] before the screenshot: plots fill in after 15-30 s in software


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def renders() -> None:
    """docs/models/NAME.png for every bundled model (those of several inputs included)."""
    import mujoco

    from mjcf.bundled import GENERATED

    (DOCS / "models").mkdir(exist_ok=True)
    for name, bundled in GENERATED.items():
        model = mujoco.MjModel.from_xml_path(str(bundled.path))
        model.vis.global_.offwidth, model.vis.global_.offheight = RENDER
        data = mujoco.MjData(model)
        mujoco.mj_forward(model, data)
        with mujoco.Renderer(model, RENDER[1], RENDER[0]) as r:
            r.update_scene(data, camera="side")
            pixels = r.render()
        from PIL import Image

        Image.fromarray(pixels).save(DOCS / "models" / f"{name}.png")
        print("wrote", DOCS / "models" / f"{name}.png")


def soft_copy(directory: Path) -> Path:
    """The bundled cylinder crank with its loop closure at MuJoCo's default softness."""
    from mjcf.bundled import bundled_path

    text = bundled_path("cylinder-crank").read_text()
    soft = re.sub(r'<equality solref="[^"]*" solimp="[^"]*"/>', "<equality/>", text, count=1)
    assert soft != text, "the loop default class was not found"
    path = directory / "soft_closure.xml"
    path.write_text(soft)
    return path


def plots() -> None:
    """docs/plot-pass.png and docs/plot-fail.png."""
    from mjcf.bundled import bundled_path
    from sim_validate import validate_model

    with tempfile.TemporaryDirectory() as tmp:
        good = validate_model(bundled_path("cylinder-crank"), out=tmp)
        bad = validate_model(soft_copy(Path(tmp)), out=tmp, name="cylinder-crank-soft")
        assert good.passed and not bad.passed, "expected one pass and one fail"
        shutil.copy(good.outputs["plot"], DOCS / "plot-pass.png")
        shutil.copy(bad.outputs["plot"], DOCS / "plot-fail.png")
    print("wrote", DOCS / "plot-pass.png", DOCS / "plot-fail.png")


@contextlib.contextmanager
def process(args: list[str], **kw: object) -> Iterator[subprocess.Popen[bytes]]:
    proc = subprocess.Popen(args, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, **kw)  # type: ignore[call-overload]
    try:
        yield proc
    finally:
        proc.terminate()
        try:
            proc.wait(10)
        except subprocess.TimeoutExpired:
            proc.kill()


async def _shoot(devtools: int, url: str, out: Path, settle: float) -> None:
    import websockets

    pages = json.load(urllib.request.urlopen(f"http://127.0.0.1:{devtools}/json"))
    page = next(p for p in pages if p.get("type") == "page")
    async with websockets.connect(page["webSocketDebuggerUrl"], max_size=2**27) as ws:
        ids = iter(range(1, 1000))

        async def call(method: str, **params: object) -> dict[str, object]:
            i = next(ids)
            await ws.send(json.dumps({"id": i, "method": method, "params": params}))
            while True:
                msg = json.loads(await ws.recv())
                if msg.get("id") == i:
                    return dict(msg.get("result", {}))

        await call(
            "Emulation.setDeviceMetricsOverride",
            width=SIZE[0],
            height=SIZE[1],
            deviceScaleFactor=1,
            mobile=False,
        )
        await call("Page.navigate", url=url)
        await asyncio.sleep(settle)
        shot = await call("Page.captureScreenshot", format="png")
        out.write_bytes(base64.b64decode(str(shot["data"])))


def viewer(rrd: Path, out: Path, settle: float = SETTLE) -> None:
    """A screenshot of `rrd` in rerun's web viewer, at SIZE."""
    web, grpc, devtools = free_port(), free_port(), free_port()
    with tempfile.TemporaryDirectory() as tmp:
        env = dict(os.environ, XDG_CONFIG_HOME=tmp)
        subprocess.run([RERUN, "analytics", "disable"], env=env, capture_output=True)
        serve = [
            str(RERUN),
            "--serve-web",
            "--bind",
            "127.0.0.1",
            "--web-viewer-port",
            str(web),
            "--port",
            str(grpc),
            str(rrd),
        ]
        chromium = [
            CHROMIUM,
            "--headless=new",
            "--no-sandbox",
            "--use-gl=angle",
            "--use-angle=swiftshader",
            "--enable-unsafe-swiftshader",
            "--enable-webgl",
            "--ignore-gpu-blocklist",
            f"--window-size={SIZE[0]},{SIZE[1]}",
            "--disable-background-networking",
            "--disable-component-update",
            "--no-first-run",
            f"--remote-debugging-port={devtools}",
            f"--user-data-dir={tmp}/chromium",
            "about:blank",
        ]
        with process(serve, env=env), process(chromium):
            time.sleep(4.0)  # both servers up
            proxy = f"rerun+http://127.0.0.1:{grpc}/proxy"
            url = f"http://127.0.0.1:{web}/?url={urllib.request.quote(proxy, safe='')}"
            asyncio.run(_shoot(devtools, url, out, settle))
    print("wrote", out)


def main() -> None:
    global SIZE
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--only", default="renders,plots,viewer")
    parser.add_argument("--settle", type=float, default=SETTLE)
    parser.add_argument("--rrd", type=Path, help="screenshot this recording only")
    parser.add_argument("--size", default=f"{SIZE[0]}x{SIZE[1]}", help="viewer window WxH")
    args = parser.parse_args()
    sys.path.insert(0, str(ROOT))
    parts = set(args.only.split(","))
    w, h = (int(v) for v in args.size.split("x"))
    SIZE = (w, h)
    if args.rrd:
        suffix = "" if SIZE == (1600, 1000) else f"-{w}x{h}"
        viewer(args.rrd, DOCS / f"viewer-{args.rrd.stem}{suffix}.png", args.settle)
        return
    if "renders" in parts:
        renders()
    if "plots" in parts:
        plots()
    if "viewer" in parts:
        with tempfile.TemporaryDirectory() as tmp:
            from mjcf.bundled import bundled_path
            from sim_validate import validate_model

            report = validate_model(bundled_path("cylinder-crank"), out=tmp)
            viewer(
                Path(report.outputs["recording"]), DOCS / "viewer-cylinder-crank.png", args.settle
            )


if __name__ == "__main__":
    main()
