"""truckdyn.report: plots (matplotlib, no pyplot state) and the self-contained HTML report."""

from truckdyn.report.html import build_report, html_page, write_page

__all__ = ["build_report", "html_page", "write_page"]
