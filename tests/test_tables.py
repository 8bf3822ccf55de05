"""Every table says what each column means, and gives each column one precision."""

from __future__ import annotations

import pytest

from gcs.bench.report import print_table
from gcs.replay_batch import SUMMARY_COLUMNS, summary_markdown


def test_a_column_without_a_meaning_is_refused() -> None:
    with pytest.raises(ValueError, match="no meaning given for p95 s"):
        print_table(
            "t", ["method", "mean s", "p95 s"], [["a", 1.0, 2.0]], {"method": "m", "mean s": "x"}
        )


def test_the_table_gives_a_column_one_precision_and_explains_it(capsys) -> None:
    explain = {"drone": "which drone", "mean s / p95 s": "mission time, s"}
    print_table("t", ["drone", "mean s", "p95 s"], [["a", 5.3, 12.0], ["b", 7.733, 9.25]], explain)
    out = capsys.readouterr().out
    for shown in ("5.300", "7.733", "12.00", " 9.25 "):  # never 5.3 beside 7.733
        assert shown in out
    assert "  drone: which drone" in out
    assert "  mean s / p95 s: mission time, s" in out


def test_a_long_meaning_wraps_under_itself(capsys) -> None:
    print_table("t", ["x"], [[1]], {"x": "word " * 40})
    lines = capsys.readouterr().out.splitlines()
    meaning = lines[lines.index(next(line for line in lines if line.startswith("  x: "))) :]
    assert len(meaning) > 1
    assert all(len(line) <= 100 for line in meaning)
    assert all(line.startswith("    ") for line in meaning[1:])


def test_the_replay_batch_summary_explains_its_columns_with_one_precision_each() -> None:
    rows = [
        ["a.mcap", 30, "2/6", 5.3, 120.0, 8, 0.9, 0.5, "source ended", ""],
        ["b.mcap", 30, "6/6", 27.733, 75.25, 12, 1.0, 0.625, "complete", ""],
    ]
    text = summary_markdown("batch", rows)
    # one precision a column (4 digits on its largest value), not 4 digits a cell (5.3)
    assert "| a.mcap | 30 | 2/6 | 5.30 | 120.0 | 8 | 0.900 | 0.500 |" in text
    assert "| b.mcap | 30 | 6/6 | 27.73 | 75.2 | 12 | 1.000 | 0.625 |" in text
    for column in SUMMARY_COLUMNS:
        assert any(
            line.startswith("- **") and column in line.split("**")[1].split(" / ")
            for line in text.splitlines()
        ), column


def test_a_long_writer_shows_a_bar_on_a_terminal_and_nothing_in_a_pipe() -> None:
    import io

    from rich.console import Console

    from gcs.cli.progress import with_bar

    piped = io.StringIO()
    assert list(with_bar(range(5), 5, "synth: frames", Console(file=piped))) == [0, 1, 2, 3, 4]
    assert piped.getvalue() == ""
    terminal = io.StringIO()
    shown = Console(file=terminal, force_terminal=True, width=80)
    assert list(with_bar(range(5), 5, "synth: frames", shown)) == [0, 1, 2, 3, 4]
    assert "synth: frames" in terminal.getvalue()
    assert "5/5" in terminal.getvalue()
