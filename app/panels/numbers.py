"""Numbers: the status line (how the run went, app/views/status.py) and the Numbers table (its figures,
app/views/numbers.py): peak and final error, peak torques, each wheel's friction demand and tipping
(docs/physics.md §10), what the plant did (§11)."""

from __future__ import annotations

from typing import TYPE_CHECKING

from ..views.status import RunReport, status_markdown
from .base import Panel, PanelContext

if TYPE_CHECKING:
    from ..views.run import RunView

__all__ = ["NumbersPanel"]


class NumbersPanel(Panel):
    """The status line (top of the controls, kept in the lecture layout) and the run's numbers.

    The session hands each published run's :class:`~app.views.status.RunReport` to :meth:`show_report`;
    a view without one (:meth:`show`) shows the numbers prepared with the view."""

    def __init__(self, ctx: PanelContext) -> None:
        super().__init__(ctx)
        self.status = ctx.gui.add_markdown("**Status:** computing…")
        self.headline = ""
        self.report: RunReport | None = None
        self._fresh_report = False  # show_report() ran for the run show() is about to get
        self._lecture = False
        with ctx.gui.add_folder("Numbers") as self.folder:
            self.markdown = ctx.gui.add_markdown("_no run yet_")

    def show(self, view: RunView) -> None:
        """The numbers prepared with the view, for a run that came without a report (the session
        shows each run's report just before, so its table, with the settling time, is not resent)."""
        if self._fresh_report:
            self._fresh_report = False
            return
        self.markdown.content = view.numbers

    def show_report(self, report: RunReport) -> None:
        """Show a run's status line and numbers (inside the run's atomic group, before :meth:`show`)."""
        self.headline = report.headline
        self.report = report
        self._fresh_report = True
        self.status.content = status_markdown(report, large=self._lecture)
        if report.numbers:
            self.markdown.content = report.numbers

    def set_lecture(self, on: bool) -> None:
        """The lecture layout keeps the status line, larger, and hides the numbers table (a debugging view)."""
        self._lecture = on
        self.folder.visible = not on
        if self.report is not None:
            self.status.content = status_markdown(self.report, large=on)
