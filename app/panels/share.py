"""The share link's controls, under the ``Run`` marker: the run's ``Fingerprint``, ``Copy link``
and the ``Share link`` box (app/tab/share.py makes the link; docs/share-link.md).

The link is made after each run and each change of the pins, so the page script
(app/server/page_assets/share.js) copies it within the click itself (browsers allow the clipboard only
then, and only on https or localhost); the box holds the same text, selectable, for a page on a
LAN address. A tab opened from a link shows, beside the fingerprint, whether its run reproduced
the sender's.
"""

from __future__ import annotations

import json
import logging
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import viser

from wmr_core import Scenario
from wmr_core.presets import PRESETS

from ..tab import share
from ..views.geometry import RUN_LAST_ORDER
from .base import Panel, PanelContext
from .form import set_value

if TYPE_CHECKING:
    from ..scene.overlay import PinnedRun
    from ..views.run import RunView

__all__ = ["SharePanel", "page_base"]

log = logging.getLogger(__name__)

#: The Fingerprint field's order after the Run marker's (the lecture checkbox is at +1e-3).
FINGERPRINT_AFTER_RUN = 5e-4
#: The box's text until the page's address is known.
WAITING = "(the link appears after the first run)"


def page_base(page: str | None) -> tuple[str | None, bool]:
    """The page's address and whether it is a secure context, from share.js's ``wmr-lab.page``
    JSON (None, False when missing or not an http(s) address)."""
    try:
        data = json.loads(page) if page else {}
        base = data.get("base") if isinstance(data, dict) else None
        secure = bool(data.get("secure")) if isinstance(data, dict) else False
    except (ValueError, TypeError):
        return None, False
    if not isinstance(base, str) or not base.startswith(("http://", "https://")) or len(base) > 500:
        return None, False
    return base, secure


def _preset_of(scenario: Scenario) -> str | None:
    return next((p.name for p in PRESETS if p.scenario == scenario), None)


class SharePanel(Panel):
    """``Fingerprint`` (read-only), ``Copy link`` and ``Share link``, built right after ``Run``."""

    def __init__(self, ctx: PanelContext) -> None:
        super().__init__(ctx)
        gui = ctx.gui
        self.fingerprint = gui.add_text(
            "Fingerprint",
            initial_value="",
            disabled=True,
            hint="8 hex digits of the run's rounded results: equal on every computer that reproduces the run",
        )
        # Right under Run (the layout's "Lecture layout" checkbox comes next), and with Run to the
        # controls' end in the lecture layout (app/tab/layout.py).
        run = getattr(ctx.actions, "run_text", None)  # the session's Run marker
        self._run_order = float(run.order) if run is not None else None
        if self._run_order is not None:
            self.fingerprint.order = self._run_order + FINGERPRINT_AFTER_RUN
        self.copy_button = gui.add_button("Copy link", icon=viser.Icon.LINK, hint="copy a link that opens this run")
        self.box = gui.add_text("Share link", initial_value=WAITING, hint="the link to this run, to select and copy")
        self.base: str | None = None
        self.secure = False
        self.value: str | None = None  # the link's lab= value, or None
        self.error: str | None = None  # why no link could be made
        self.expected: share.SharedRun | None = None  # the run a link asked for
        self._scenario: Scenario | None = None
        self._fingerprint: str | None = None
        self._pins: tuple[Scenario, ...] = ()
        self.copy_button.on_click(ctx.guard(self._copied))

    def set_lecture(self, on: bool) -> None:
        """The fingerprint stays beside Run, which the lecture layout moves to the controls' end."""
        if self._run_order is not None:
            self.fingerprint.order = (RUN_LAST_ORDER if on else self._run_order) + FINGERPRINT_AFTER_RUN

    # -- what the session tells it -------------------------------------------------------
    def set_page(self, page: str | None) -> None:
        """The page's address (share.js's JSON), read when the tab connected."""
        self.base, self.secure = page_base(page)
        self._refresh()

    def expect(self, shared: share.SharedRun) -> None:
        """This tab was opened from ``shared``: its runs of that scenario say whether they match."""
        self.expected = shared
        if self._scenario is not None and self._fingerprint is not None:
            set_value(self.fingerprint, self._fingerprint_text(self._scenario, self._fingerprint))

    def show(self, view: RunView) -> None:
        fp = view.fingerprint  # a worker's view has it: its run is not here (app/views/run.py LazyRun)
        if fp is None:
            fp = share.fingerprint(view.result, view.error_ends)  # the error's ends from the view
        self._scenario, self._fingerprint = view.scenario, fp
        set_value(self.fingerprint, self._fingerprint_text(view.scenario, fp))
        self._refresh()

    def show_pins(self, pins: Sequence[PinnedRun]) -> None:
        """The pinned runs changed: they travel with the link."""
        scenarios = tuple(p.view.scenario for p in pins)
        if len(scenarios) == len(self._pins) and all(a is b for a, b in zip(scenarios, self._pins, strict=True)):
            return  # a publish asks every run: the same pins make the same link
        self._pins = scenarios
        self._refresh()

    # -- the link ----------------------------------------------------------------------------
    def _fingerprint_text(self, scenario: Scenario, fp: str) -> str:
        expected = self.expected
        if expected is None or expected.fingerprint is None or expected.scenario != scenario:
            return fp
        if expected.fingerprint == fp:
            return f"{fp} (same as the link's)"
        return f"{fp} (the link's was {expected.fingerprint})"

    def _refresh(self) -> None:
        scenario = self._scenario
        if scenario is None:
            return
        try:
            self.value = share.encode(
                scenario, preset=_preset_of(scenario), pins=self._pins, fingerprint=self._fingerprint
            )
            self.error = None
        except share.ShareLinkError as exc:
            self.value, self.error = None, str(exc)
        if self.base is None:
            return
        text = share.link_url(self.base, self.value) if self.value is not None else f"(no link: {self.error})"
        if self.box.value != text:
            set_value(self.box, text)

    @property
    def url(self) -> str | None:
        """The link to the run on screen (None before the page's address is known)."""
        return None if self.value is None or self.base is None else share.link_url(self.base, self.value)

    def _copied(self, _event: Any) -> None:
        """The click itself is the page script's (share.js copies the box's text); this says so."""
        if self.value is None:
            raise ValueError(f"Copy link: {self.error or 'no run on screen yet'}")
        if self.base is None:
            raise ValueError("Copy link: the page's address is not known yet; try again in a moment")
        notify = getattr(self.ctx.actions, "notify", None)  # the session's (app/tab/session.py)
        if notify is None:
            return
        if self.secure:
            notify("Link copied", "The link to this run is on the clipboard and in Share link.", "green")
        else:
            notify(
                "Copy the link",
                "The link is selected in Share link; if pasting does not give it, press Ctrl+C (over "
                "http, away from localhost, a browser may keep its clipboard from the page).",
                "green",
            )
