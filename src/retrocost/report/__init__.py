"""The HTML verification report, the terminal progress bar and the browser check."""

from .html import write_index, write_report
from .progress import ProgressBar

__all__ = ["write_report", "write_index", "ProgressBar"]
