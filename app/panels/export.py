"""Export folder: download the run (CSV, JSON) or its plotted series (CSV), save the scenario, load one by upload."""

from __future__ import annotations

import viser

from .base import Panel, PanelContext

#: Button label -> what :meth:`app.session.Session.download` exports.
DOWNLOADS = (
    ("Download run CSV", "csv", viser.Icon.DOWNLOAD),
    ("Download run JSON", "json", viser.Icon.DOWNLOAD),
    ("Download plotted series (CSV)", "plots", viser.Icon.CHART_LINE),
    ("Save scenario JSON", "scenario", viser.Icon.DEVICE_FLOPPY),
)


class ExportPanel(Panel):
    """One button per entry of :data:`DOWNLOADS`, and the scenario upload."""

    def __init__(self, ctx: PanelContext) -> None:
        super().__init__(ctx)
        gui, guard, actions = ctx.gui, ctx.guard, ctx.actions
        self.buttons: dict[str, viser.GuiButtonHandle] = {}
        with gui.add_folder("Export", expand_by_default=False):
            for label, what, icon in DOWNLOADS:
                self.buttons[what] = button = gui.add_button(label, icon=icon)
                button.on_click(guard(lambda _event, what=what: actions.download(what)))
            self.upload = gui.add_upload_button(
                "Load scenario JSON", icon=viser.Icon.UPLOAD, mime_type="application/json"
            )

        @self.upload.on_upload
        @guard
        def _(_event: viser.GuiEvent) -> None:
            f = self.upload.value
            actions.upload(f.name, f.content)
