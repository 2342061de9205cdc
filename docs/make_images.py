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
import signal
import socket
import subprocess
import sys
import tempfile
import textwrap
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
SUPERSAMPLE = 2  # rendered this many times larger, then cropped and scaled down
BACKGROUND = (0.96, 0.96, 0.95)  # the renders' flat sky
MARGIN = 0.08  # around the mechanism, of its extent
LABEL = 70  # [px] above the mechanism for its name and figures
# [s] before the screenshot: plots fill in after 15-30 s in software on an idle machine;
# at load ~10 on 2 cores, 60 s still showed rerun's welcome screen and 150 s the plots.
SETTLE = 150.0


FIGURES = DOCS / "figures.md"
_made: dict[str, str] = {}  # figure (relative to docs/) -> the part of this script that made it


def record(path: Path, part: str) -> None:
    """`path` was written by `part`: its row in docs/figures.md names this machine."""
    _made[str(path.relative_to(DOCS))] = part
    print("wrote", path)


def machine() -> tuple[str, str]:
    """This machine (CPU model, cores, load) and the versions that drew the figures."""
    from importlib.metadata import version

    cpu = "unknown CPU"
    with contextlib.suppress(OSError):
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    load = ", ".join(f"{v:.1f}" for v in os.getloadavg())
    where = f"{cpu}, {os.cpu_count()} cores, load {load}"
    versions = [f"{p} {version(p)}" for p in ("mujoco", "rerun-sdk", "matplotlib")]
    if "viewer" in _made.values() and shutil.which(CHROMIUM):
        out = subprocess.run([CHROMIUM, "--version"], capture_output=True, text=True)
        versions.append(out.stdout.strip().split(" built")[0])
    return where, ", ".join(versions)


def write_captions() -> None:
    """docs/figures.md: a row per figure with the date, machine and versions of the run
    that last made it (rows of figures not made this time are kept)."""
    rows = {}
    if FIGURES.exists():
        for line in FIGURES.read_text().splitlines():
            if line.startswith("| `"):
                rows[line.split("`")[1]] = line
    where, versions = machine()
    date = time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime())
    for figure, part in _made.items():
        rows[figure] = f"| `{figure}` | `--only {part}` | {date} | {where} | {versions} |"
    for png in sorted(DOCS.rglob("*.png")):  # a figure no run of this script has recorded
        figure = str(png.relative_to(DOCS))
        rows.setdefault(figure, f"| `{figure}` | not recorded (made before this table) | | | |")
    FIGURES.write_text(
        "# How the figures were made\n\n"
        "Every image under `docs/` is made by `docs/make_images.py` (not part of CI): "
        "`python docs/make_images.py [--only renders,plots,viewer]`; its docstring says what "
        "each part needs. Each row is written by the run that made that figure, naming the "
        "machine it ran on (figures of timings or of a viewer depend on it).\n\n"
        "| figure | made by | date | machine | versions |\n|---|---|---|---|---|\n"
        + "\n".join(rows[k] for k in sorted(rows))
        + "\n"
    )
    print("wrote", FIGURES)


def _wait_for_port(port: int, within: float = 120.0) -> None:
    deadline = time.monotonic() + within
    while time.monotonic() < deadline:
        with socket.socket() as s, contextlib.suppress(OSError):
            s.connect(("127.0.0.1", port))
            return
        time.sleep(0.2)
    raise SystemExit(f"nothing listens on port {port} after {within:g} s")


def _viewer_url(log: Path, within: float = 120.0) -> str:
    """The address `rerun --serve-web` prints ("connect at URL") in its `log`."""
    deadline = time.monotonic() + within
    while time.monotonic() < deadline:
        text = re.sub(r"\x1b\[[0-9;]*m", "", log.read_text(errors="replace"))  # colours
        found = re.search(r"connect at (http\S+)", text)
        if found:
            return found.group(1)
        time.sleep(0.2)
    raise SystemExit(f"rerun printed no address to connect at in {within:g} s: {log}")


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def renders() -> None:
    """docs/models/NAME.png for every bundled model (those of several inputs included): on a
    light background, centred on the mechanism (cropped to the drawn geoms' extent, found by
    segmentation), labelled with the model's name and parameters."""
    import mujoco
    import numpy as np
    from PIL import Image, ImageDraw, ImageFont

    from mjcf.bundled import GENERATED
    from mjcf.model.custom_fields import read_metadata

    (DOCS / "models").mkdir(exist_ok=True)
    width, height = RENDER[0] * SUPERSAMPLE, RENDER[1] * SUPERSAMPLE
    for name, bundled in GENERATED.items():
        spec = mujoco.MjSpec.from_file(str(bundled.path))
        spec.add_texture(
            name="docs_background", type=mujoco.mjtTexture.mjTEXTURE_SKYBOX,
            builtin=mujoco.mjtBuiltin.mjBUILTIN_FLAT, rgb1=BACKGROUND, rgb2=BACKGROUND,
            width=16, height=16,
        )  # fmt: skip
        model = spec.compile()
        model.vis.global_.offwidth, model.vis.global_.offheight = width, height
        data = mujoco.MjData(model)
        mujoco.mj_forward(model, data)
        with mujoco.Renderer(model, height, width) as r:
            r.update_scene(data, camera="side")
            pixels = r.render()
            r.enable_segmentation_rendering()
            drawn = r.render()[:, :, 0] >= 0
        rows, cols = np.flatnonzero(drawn.any(axis=1)), np.flatnonzero(drawn.any(axis=0))
        box = _framed(cols[0], rows[0], cols[-1] + 1, rows[-1] + 1, width, height)
        canvas = Image.new("RGB", (box[2] - box[0], box[3] - box[1]), _rgb255(BACKGROUND))
        canvas.paste(Image.fromarray(pixels), (-box[0], -box[1]))
        image = canvas.resize(RENDER, Image.Resampling.LANCZOS)
        meta = read_metadata(model)
        figures = ", ".join(f"{k} = {v:.3g} {meta.units[k]}" for k, v in meta.parameters.items())
        draw = ImageDraw.Draw(image)
        draw.text((16, 12), name, fill=(20, 20, 20), font=ImageFont.load_default(size=24))
        small = ImageFont.load_default(size=15)
        for i, line in enumerate(textwrap.wrap(figures, width=125)):
            draw.text((16, 44 + 19 * i), line, fill=(70, 70, 70), font=small)
        path = DOCS / "models" / f"{name}.png"
        image.save(path)
        record(path, "renders")


def _framed(x0: int, y0: int, x1: int, y1: int, w: int, h: int) -> tuple[int, int, int, int]:
    """The box of RENDER's aspect centred on (x0, y0)-(x1, y1), with a margin and room at
    the top for the label (it may reach past the image: the rest is background)."""
    cx, cy = (x0 + x1) / 2, (y0 + y1) / 2
    bw, bh = (x1 - x0) * (1 + 2 * MARGIN), (y1 - y0) * (1 + 2 * MARGIN) + LABEL * SUPERSAMPLE
    aspect = RENDER[0] / RENDER[1]
    bw, bh = max(bw, bh * aspect), max(bh, bw / aspect)
    cy -= LABEL * SUPERSAMPLE / 2  # the label's room above the mechanism
    return (round(cx - bw / 2), round(cy - bh / 2), round(cx + bw / 2), round(cy + bh / 2))


def _rgb255(rgb: tuple[float, float, float]) -> tuple[int, int, int]:
    r, g, b = (round(255 * c) for c in rgb)
    return r, g, b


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
    record(DOCS / "plot-pass.png", "plots")
    record(DOCS / "plot-fail.png", "plots")


@contextlib.contextmanager
def process(
    args: list[str], log: Path | None = None, **kw: object
) -> Iterator[subprocess.Popen[bytes]]:
    """`args` running for the block, in a process group of its own that is ended with it:
    `rerun` is a Python wrapper that starts the real server as its child, and ending the
    wrapper alone leaves the server listening (so does Chromium's zygote)."""
    sink = open(log, "wb") if log else subprocess.DEVNULL  # noqa: SIM115 (closed below)
    proc = subprocess.Popen(  # type: ignore[call-overload]
        args, stdout=sink, stderr=subprocess.STDOUT, start_new_session=True, **kw
    )
    try:
        yield proc
    finally:
        for signum, patience in ((signal.SIGTERM, 10.0), (signal.SIGKILL, 5.0)):
            with contextlib.suppress(ProcessLookupError):
                os.killpg(proc.pid, signum)
            try:
                proc.wait(patience)
                break
            except subprocess.TimeoutExpired:
                continue
        if log:
            sink.close()  # type: ignore[union-attr]


async def _shoot(devtools: int, url: str, out: Path, settle: float, size: tuple[int, int]) -> None:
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
            width=size[0],
            height=size[1],
            deviceScaleFactor=1,
            mobile=False,
        )
        await call("Page.navigate", url=url)
        await asyncio.sleep(settle)
        shot = await call("Page.captureScreenshot", format="png")
        out.write_bytes(base64.b64decode(str(shot["data"])))


def viewer(rrd: Path, out: Path, settle: float, size: tuple[int, int]) -> None:
    """A screenshot of `rrd` in rerun's web viewer, in a window of `size`."""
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
            f"--window-size={size[0]},{size[1]}",
            "--disable-background-networking",
            "--disable-component-update",
            "--no-first-run",
            f"--remote-debugging-port={devtools}",
            f"--user-data-dir={tmp}/chromium",
            "about:blank",
        ]
        log = Path(tmp) / "rerun.log"
        with process(serve, log, env=env), process(chromium):
            for port in (web, grpc, devtools):  # every server up (seconds under load)
                _wait_for_port(port)
            url = _viewer_url(log)  # the address rerun prints, as a person would open it
            asyncio.run(_shoot(devtools, url, out, settle, size))
    record(out, "viewer")


# The viewer screenshots: the bundled model, and the window size (a laptop's for the
# excavator, whose four plots must stay readable there).
SCREENSHOTS = (("cylinder-crank", SIZE), ("excavator", (1280, 800)))


def _shot_name(stem: str, size: tuple[int, int]) -> Path:
    suffix = "" if size == SIZE else f"-{size[0]}x{size[1]}"
    return DOCS / f"viewer-{stem}{suffix}.png"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--only", default="renders,plots,viewer")
    parser.add_argument("--settle", type=float, default=SETTLE)
    parser.add_argument("--rrd", type=Path, help="screenshot this recording only")
    parser.add_argument("--size", default=f"{SIZE[0]}x{SIZE[1]}", help="viewer window WxH")
    args = parser.parse_args()
    # A SIGTERM (a timeout) unwinds like Ctrl-C, so the servers' groups are ended too.
    signal.signal(signal.SIGTERM, lambda signum, frame: sys.exit(128 + signum))
    os.environ.setdefault("MUJOCO_GL", "egl")  # offscreen renders; osmesa works too
    sys.path.insert(0, str(ROOT))
    parts = set(args.only.split(","))
    if args.rrd:
        w, h = (int(v) for v in args.size.split("x"))
        viewer(args.rrd, _shot_name(args.rrd.stem, (w, h)), args.settle, (w, h))
    if "renders" in parts and not args.rrd:
        renders()
    if "plots" in parts and not args.rrd:
        plots()
    if "viewer" in parts and not args.rrd:
        with tempfile.TemporaryDirectory() as tmp:
            from mjcf.bundled import bundled_path
            from sim_validate import validate_model

            for name, size in SCREENSHOTS:
                report = validate_model(bundled_path(name), out=tmp)
                rrd = Path(report.outputs["recording"])
                viewer(rrd, _shot_name(name, size), args.settle, size)
    write_captions()


if __name__ == "__main__":
    main()
