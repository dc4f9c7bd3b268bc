"""Export folder: download the run (CSV, JSON), save the scenario, load one by upload."""

from __future__ import annotations

import viser


class ExportPanel:
    def __init__(self, gui: viser.GuiApi, guard, on_download, on_upload) -> None:
        with gui.add_folder("Export", expand_by_default=False):
            self.csv = gui.add_button("Download run CSV", icon=viser.Icon.DOWNLOAD)
            self.json = gui.add_button("Download run JSON", icon=viser.Icon.DOWNLOAD)
            self.scenario = gui.add_button("Save scenario JSON", icon=viser.Icon.DEVICE_FLOPPY)
            self.upload = gui.add_upload_button(
                "Load scenario JSON", icon=viser.Icon.UPLOAD, mime_type="application/json"
            )

        for button, what in ((self.csv, "csv"), (self.json, "json"), (self.scenario, "scenario")):
            button.on_click(guard(lambda _event, what=what: on_download(what)))

        @self.upload.on_upload
        @guard
        def _(_event) -> None:
            f = self.upload.value
            on_upload(f.name, f.content)
