"""The rendering package: escapers, table writers and the axes, on tiny inputs with exact results."""

import io
import json
from pathlib import Path
from xml.etree import ElementTree

import numpy as np

from aia_engine.bench.compare import write_comparison
from aia_engine.render import csv, html, markdown
from aia_engine.render.numbers import points
from aia_engine.render.svg import Axes, coord


def test_each_format_escapes_its_own_special_characters_and_shows_control_characters():
    # The escape that shows a control character is itself shown literally.
    assert markdown.escape("push_button *x* _y_ a|b <i>\x1b") == (
        "push_button \\*x\\* \\_y\\_ a\\|b \\<i\\>\\\\x1b"
    )
    assert html.escape('<a href="x">it\'s</a>\x07') == "&lt;a href=&quot;x&quot;&gt;it&#x27;s&lt;/a&gt;\\x07"


def test_table_writers_write_every_format_the_same_way():
    assert markdown.table(["name", "n"], [["a|b", "1"]]) == "| name | n |\n| --- | ---: |\n| a\\|b | 1 |"
    assert html.table(["name", "n"], [["<x>", "1"], ["total", "2"]], total_last=True) == (
        "<table><thead><tr><th>name</th><th>n</th></tr></thead><tbody>"
        '<tr><td>&lt;x&gt;</td><td class="n">1</td></tr>'
        '<tr class="total"><td>total</td><td class="n">2</td></tr></tbody></table>'
    )
    assert csv.table(["a", "b"], [[1, None], ["x,y", 0.5]]) == 'a,b\n1,\n"x,y",0.5\n'


def test_axes_place_values_linearly_or_on_a_log_scale():
    axes = Axes(10, 20, 100.0, 50, x_max=4)
    assert (axes.x(0), axes.x(2), axes.right, axes.bottom) == (10.0, 60.0, 110.0, 70)
    assert (axes.y(0), axes.y(0.5), axes.y(1)) == (70.0, 45.0, 20.0)
    log = Axes(0, 0, 10, 100, y_low=0.01, y_high=1.0, log=True)
    assert (log.y(1.0), log.y(0.1), log.y(0.01)) == (0.0, 50.0, 100.0)
    assert (coord(48), coord(48.0), coord(2.25)) == ("48", "48.0", "2.2")


def test_axes_grid_draws_a_line_and_a_label_per_tick():
    grid = Axes(40, 0, 100, 10).grid((0, 1.0), lambda t: f"{t:.0%}", lambda t: 'stroke="#000"')
    assert grid == [
        '<line x1="40" y1="10.0" x2="140" y2="10.0" stroke="#000"/>',
        '<text x="34" y="14.0" text-anchor="end">0%</text>',
        '<line x1="40" y1="0.0" x2="140" y2="0.0" stroke="#000"/>',
        '<text x="34" y="4.0" text-anchor="end">100%</text>',
    ]


def test_the_comparison_table_escapes_names_that_would_break_its_rows(tmp_path):
    result = {"sessions": [], "rows": [
        {"task": "a|b", "method": "m*", "round": 1, "seeds": 2, "success_rates": [0.5, 1.0],
         "mean": 0.75, "interval95": [0.5, 1.0], "paper": None},
    ]}
    write_comparison(result, tmp_path / "cmp.md")
    row = (tmp_path / "cmp.md").read_text().splitlines()[-1]
    assert row == "| a\\|b | m\\* | 1 | 2 | 75% (50%–100%) | 50%, 100% | – |"
    assert json.loads(Path(tmp_path / "cmp.json").read_text()) == result


def test_a_sweep_named_with_a_control_character_still_gives_well_formed_figures(tmp_path):
    from test_sweep import synthetic_sweep

    from aia_engine.bench.sweep.report import collect_pages, write_report

    synthetic_sweep(tmp_path, name="bell\x07", description="tab\x1bcolour")
    write_report(collect_pages([tmp_path]), tmp_path / "out", None)
    for figure in ("bell-heatmap.svg", "bell-rounds.svg"):
        title = ElementTree.parse(tmp_path / "out" / figure).getroot().find("{http://www.w3.org/2000/svg}title")
        assert title.text.startswith("bell\\x07")
    text = (tmp_path / "out" / "bell.md").read_text()
    assert "\x07" not in text and "\x1b" not in text and "tab\\\\x1bcolour" in text


def test_a_half_block_picture_keeps_the_aspect_and_measures_its_width():
    from rich.console import Console
    from rich.table import Table

    from aia_engine.render.halfblock import HalfBlockEncoder

    rgb = np.zeros((48, 64, 3), np.uint8)
    rgb[24:] = 255  # 48 x 64 pixels at 16 cells wide: 12 pixel rows, 6 cells
    picture = HalfBlockEncoder().picture(rgb, 16)
    assert len(picture.lines) == 6 and all(sum(len(s.text) for s in line) == 16 for line in picture.lines)
    grid = Table.grid(padding=(0, 2))
    grid.add_row(picture, "label")
    console = Console(width=80, color_system=None, file=io.StringIO())
    with console.capture() as capture:
        console.print(grid)
    lines = capture.get().splitlines()
    assert len(lines) == 6 and all(line.startswith("\u2580" * 16 + "  ") for line in lines)
    assert lines[0].rstrip().endswith("label")


def test_points_are_signed_whole_points_and_a_difference_of_nothing_is_plus_zero():
    assert [points(v) for v in (0.3, -0.06, 0.004, -0.004)] == ["+30", "-6", "+0", "+0"]
    assert points((-0.18 + 0.18 - 1e-17) / 2) == "+0"  # the mean of two seeds that cancel
    assert points(0.125) == "+12" and points(0.135) == "+14"  # halves to even, as format does
