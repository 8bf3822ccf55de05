"""The help screen (?): every key and what it does, generated from the action table."""

from __future__ import annotations

from typing import ClassVar

from rich.table import Table
from textual.app import ComposeResult
from textual.binding import Binding, BindingType
from textual.containers import VerticalScroll
from textual.screen import ModalScreen
from textual.widgets import Static

from gcs.console.actions import ACTIONS

KEY_NAMES = {
    "question_mark": "?",
    "left_square_bracket": "[",
    "right_square_bracket": "]",
    "less_than_sign": "<",
    "greater_than_sign": ">",
    "full_stop": ".",
    "comma": ",",
}

VIDEO_KEYS = (
    ("drag", "mouse: draw a box on the video to mark a target"),
    ("arrows", "move the selection box"),
    ("shift+arrows", "resize the selection box (+ / - scale it)"),
    ("enter / escape", "confirm / cancel the selection"),
    ("ctrl+p", "command palette: every action by name"),
)

LEGEND = (
    "Video and map: a coloured box is a tracked target, labelled with its id (the same id and "
    "colour in the tables, the events, the recordings and the plots); 3? = target 3 lost (dashed "
    "orange box); 3✓ = target 3 visited (grey); + = where the plan meets the target, #2 = its "
    "place in the tour (2nd to visit), never an id; yellow line = planned path; ◆ = drone; "
    "H = home. Map ellipses are 2-sigma position uncertainty. Targets table: # = tour place, "
    "eta = seconds to the intercept. Plan: order in target ids, next first; changes = how often "
    "the order changed, and how often it changed back within 5 s (back and forth)."
)


def key_label(keys: str) -> str:
    return " / ".join(KEY_NAMES.get(k, k) for k in keys.split(","))


def help_table() -> Table:
    table = Table(box=None, padding=(0, 2), show_header=False)
    table.add_column(style="bold cyan", no_wrap=True)
    table.add_column(style="bold")
    table.add_column()
    for a in ACTIONS:
        table.add_row(key_label(a.keys), a.title, a.help)
    for key, text in VIDEO_KEYS:
        table.add_row(key, "", text)
    return table


class HelpScreen(ModalScreen[None]):
    DEFAULT_CSS = """
    HelpScreen { align: center middle; }
    HelpScreen > VerticalScroll {
        width: 90%; max-width: 110; height: 90%; border: thick $accent; background: $surface;
        padding: 0 1;
    }
    """
    BINDINGS: ClassVar[list[BindingType]] = [
        Binding("escape,question_mark,q,f1", "dismiss", "close")
    ]

    def compose(self) -> ComposeResult:
        with VerticalScroll() as scroll:
            scroll.border_title = "uavgcs console: keys"
            yield Static(help_table())
            yield Static("\n" + LEGEND)
