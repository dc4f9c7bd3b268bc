"""Export folder: share the run (standalone HTML replay, GIF/MP4 video, PNG/SVG charts), download its
data (CSV with a header block of units and scenario, JSON, the plotted series), save the scenario, load
one by upload.

Where an export needs the ``media`` extra and it is not installed, its button is disabled and its
label says what to install (:func:`app.exports.missing_extra`), so nothing fails on a click.
"""

from __future__ import annotations

import viser

from .. import exports
from .base import Panel, PanelContext

#: Button label -> what :meth:`app.tab.session.Session.download` exports (:func:`app.exports.export_run`).
DOWNLOADS = (
    ("Export replay (HTML)", "html", viser.Icon.PLAYER_PLAY),
    ("Export video (GIF)", "gif", viser.Icon.MOVIE),
    ("Export video (MP4)", "mp4", viser.Icon.MOVIE),
    ("Export charts (PNG)", "png", viser.Icon.PHOTO),
    ("Export charts (SVG)", "svg", viser.Icon.VECTOR),
    ("Download run CSV", "csv", viser.Icon.DOWNLOAD),
    ("Download run JSON", "json", viser.Icon.DOWNLOAD),
    ("Download plotted series (CSV)", "plots", viser.Icon.CHART_LINE),
    ("Save scenario JSON", "scenario", viser.Icon.DEVICE_FLOPPY),
)


def button_label(label: str, what: str) -> tuple[str, str | None]:
    """The button's label and hint: with what to install appended when its extra is missing."""
    missing = exports.missing_extra(what)  # looked up on the module: one check for the GUI, the CLI and tests
    if missing is None:
        return label, None
    return f"{label}: needs the media extra", missing


class ExportPanel(Panel):
    """One button per entry of :data:`DOWNLOADS`, and the scenario upload."""

    def __init__(self, ctx: PanelContext) -> None:
        super().__init__(ctx)
        gui, guard, actions = ctx.gui, ctx.guard, ctx.actions
        self.buttons: dict[str, viser.GuiButtonHandle] = {}
        with gui.add_folder("Export", expand_by_default=False) as self.folder:
            for label, what, icon in DOWNLOADS:
                text, missing = button_label(label, what)
                self.buttons[what] = button = gui.add_button(
                    text, icon=icon, hint=missing, disabled=missing is not None
                )
                button.on_click(guard(lambda _event, what=what: actions.download(what)))
            self.upload = gui.add_upload_button(
                "Load scenario JSON", icon=viser.Icon.UPLOAD, mime_type="application/json"
            )

        @self.upload.on_upload
        @guard
        def _(_event: viser.GuiEvent) -> None:
            f = self.upload.value
            actions.upload(f.name, f.content)

    def set_lecture(self, on: bool) -> None:
        """Hidden in the lecture layout (exports are prepared before or after a lecture)."""
        self.folder.visible = not on
