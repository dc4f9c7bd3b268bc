"""Take the README screenshot of the lab from a real (headless) Chromium.

Run from the repository root (it imports ``bench``):

    python -m scripts.screenshot --lecture             # -> static/screenshot.png (the README's)
    python -m scripts.screenshot --out shot.png --trajectory spline --size 1366x768 --pins ""
    python -m scripts.screenshot --out phone.png --size 390x844

Starts the lab in-process on a free loopback port, opens it in Debian's Chromium, waits until
the run is on screen and the 3D view has painted the paths, optionally starts playback, and
saves a full-window PNG. By default it first pins the runs at λ = 1 and λ = 4 beside the λ = 2 run
(``--pins``): the picture shows each run named by its λ in the legends and the runs table.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

from labharness.browser import CHROMIUM, launch_chromium
from labharness.wait import wait_for

REPO = Path(__file__).resolve().parents[1]


def _size(text: str) -> tuple[int, int]:
    """``"1920x1080"`` -> ``(1920, 1080)``."""
    try:
        w, h = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected WIDTHxHEIGHT, e.g. 1920x1080, got {text!r}") from None
    if not (100 <= w <= 8000 and 100 <= h <= 8000):
        raise argparse.ArgumentTypeError(f"width and height must be 100 to 8000 pixels, got {text!r}")
    return w, h


def _lams(text: str) -> tuple[float, ...]:
    """``"1,4"`` -> ``(1.0, 4.0)``; ``""`` -> ``()``."""
    try:
        return tuple(float(v) for v in text.split(",") if v.strip())
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected λ values separated by commas, e.g. 1,4, got {text!r}") from None


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=str(REPO / "static" / "screenshot.png"))
    ap.add_argument("--trajectory", choices=("line", "circle", "spline"), default="circle")
    ap.add_argument("--width", type=int, default=1920)
    ap.add_argument("--height", type=int, default=1080)  # a 1080p projector
    ap.add_argument("--lecture", action="store_true", help="the lecture layout (as `wmr-lab --lecture`)")
    ap.add_argument("--preset", help="load this preset (wmr_core.presets) before the screenshot")
    ap.add_argument("--size", type=_size, help="WIDTHxHEIGHT, e.g. 1920x1080 or 390x844 (overrides --width/--height)")
    ap.add_argument("--time", type=float, default=2.5, help="playback time shown [s]")
    ap.add_argument(
        "--pins",
        type=_lams,
        default=(1.0, 4.0),
        help='pin a run at each of these λ first, comma-separated (default "1,4"; "" for none)',
    )
    ap.add_argument("--chromium", default=CHROMIUM)
    args = ap.parse_args()
    if args.size is not None:
        args.width, args.height = args.size

    from playwright.sync_api import sync_playwright

    from app.panels.controller import ControllerPanel
    from app.panels.form import set_value
    from app.server.lab import LabServer

    lab = LabServer("127.0.0.1", 0, lecture=args.lecture)
    try:
        with sync_playwright() as p, tempfile.TemporaryDirectory() as profile:
            ctx = launch_chromium(
                p, profile, executable=args.chromium, viewport={"width": args.width, "height": args.height}
            )
            page = ctx.new_page()
            page.goto(lab.url)
            session = lab.wait_for_sessions(1, 60)[0]
            session.wait_idle(20)
            if args.trajectory != session.form.kind:
                set_value(session.trajectory.kind, args.trajectory)  # as the dropdown would
                session.wait_idle(20)
            if args.preset:
                session.load_preset(args.preset)
                session.wait_idle(20)
            if args.pins:  # each pinned run named by its λ beside the run on screen
                lam = session.panel(ControllerPanel).control("lam")
                final = float(lam.value)

                def run_at(value: float) -> None:
                    set_value(lam, value)
                    session.wait_idle(20)

                    def done() -> bool:
                        run = session.current
                        return run is not None and run.scenario.controller.ideal_lambda() == value

                    wait_for(done, 30, f"the λ = {value:g} run")

                for value in args.pins:
                    run_at(value)
                    session.pin_run()
                run_at(final)
                wait_for(lambda: len(session.pinned()) == len(args.pins), 30, "the pinned runs")
            session.reframe_next_run()  # frame the camera on the chosen path
            session.form.changed()
            session.wait_idle(20)
            session.scrub(args.time)
            page.get_by_text("Connected", exact=True).first.wait_for(timeout=60_000)
            page.wait_for_function("Object.keys((window.__viserTestpoints||{}).uplots||{}).length >= 3", timeout=60_000)
            # Close the software-rendering toast (it may appear late), then let SwiftShader paint.
            quiet_since = [time.monotonic()]

            def closed_for_3_s() -> bool:
                buttons = page.locator("button.mantine-Notification-closeButton").all()
                if buttons:
                    quiet_since[0] = time.monotonic()
                for button in buttons:
                    try:
                        button.click(timeout=2000)
                    except Exception:  # noqa: BLE001 - a toast that closed by itself: nothing to click
                        pass
                return time.monotonic() - quiet_since[0] >= 3

            wait_for(closed_for_3_s, 20, "no toast for 3 s", 0.3, fail=False)
            # The toast is an artefact of headless software WebGL, not of the lab: keep it off the picture.
            page.add_style_tag(content=".mantine-Notifications-root{display:none !important}")
            page.wait_for_timeout(3000)
            Path(args.out).parent.mkdir(parents=True, exist_ok=True)
            page.screenshot(path=args.out)
            ctx.close()
    finally:
        lab.stop()
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
