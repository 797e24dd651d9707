"""The report's document model and its markdown renderer."""
import pytest

from pp3rss.document import Document, Table, md_cell, to_markdown


def _split_row(line):
    """Cells of a GitHub markdown table row: split at '|' not preceded by a backslash."""
    import re
    return [c.strip() for c in re.split(r"(?<!\\)\|", line.strip())[1:-1]]


def test_table_cells_with_pipes_do_not_split_rows():
    doc = Document()
    doc.table(["motion", "peak |Q| [N]", "x"], [["yaw", "|Q . q-dot|", ""], ["", "a\\b", "1"]])
    lines = to_markdown(doc).splitlines()
    assert len(lines) == 4
    for line in lines[:1] + lines[2:]:
        assert len(_split_row(line)) == 3
    assert _split_row(lines[0])[1] == r"peak \|Q\| [N]"
    assert lines[2] == r"| yaw | \|Q . q-dot\| | |"
    assert md_cell("a\\b") == "a\\\\b"


def test_blocks_render_in_order_separated_by_blank_lines():
    doc = Document()
    doc.heading("Title", 1)
    doc.paragraph("Robot: **paper**, files in `data/`.")
    doc.figure("f.png", "yaw")
    doc.code("a = 1\n", "toml")
    doc.raw(html="<p>only in HTML</p>")
    doc.raw(markdown="raw md\n")
    assert to_markdown(doc) == ("# Title\n\nRobot: **paper**, files in `data/`.\n\n"
                                "![yaw](f.png)\n\n```toml\na = 1\n```\n\nraw md\n")
    assert doc.title == "Title"


def test_table_rows_must_match_the_header():
    with pytest.raises(ValueError, match="row 0 has 2 cells, the header 3"):
        Table(["a", "b", "c"], [["1", "2"]])


def test_html_escapes_text_and_keeps_table_cells_whole():
    from pp3rss.document import to_html
    doc = Document()
    doc.heading("Report <1>", 1)
    doc.paragraph("Robot **a<b**, `x&y`, [view](v.html).")
    doc.heading("Sizing")
    doc.verdict("drives must cover 10 N", "ok")
    doc.table(["motion", "peak |Q| [N]"], [["<yaw>", "1.5e-3"], ["", "-"]])
    doc.figure("f.png", "a \"figure\"")
    doc.code("x = '<a>'\n", "toml")
    doc.raw(markdown="only md")
    page = to_html(doc)
    assert "<title>Report &lt;1&gt;</title>" in page
    assert "<p>Robot <strong>a&lt;b</strong>, <code>x&amp;y</code>, " \
           '<a href="v.html">view</a>.</p>' in page
    assert '<p class="verdict ok"><strong>Verdict:</strong> drives must cover 10 N</p>' in page
    assert "<th>peak |Q| [N]</th>" in page
    assert '<tr><td>&lt;yaw&gt;</td><td class="num">1.5e-3</td></tr>' in page
    assert '<img src="f.png" alt="a &quot;figure&quot;">' in page
    assert "x = '&lt;a&gt;'" in page and "only md" not in page
    assert '<nav><a href="#sizing">Sizing</a></nav>' in page and 'id="sizing"' in page
    assert "src=\"http" not in page and "href=\"http" not in page
    assert "> **Verdict:** drives must cover 10 N" in to_markdown(doc)


def test_verdicts_follow_the_numbers():
    """The engine and power verdicts say 'exact' or 'disagrees' from the numbers, not always."""
    import numpy as np
    from pp3rss.report import MotionResult, _engine_verdict, _power_verdict
    from pp3rss.validation import Comparison

    def results(rel, pb):
        c = Comparison("pinocchio", np.zeros((2, 6)), np.ones(6), np.zeros(6),
                       np.asarray(rel) * 1.0, np.asarray(rel) * 1.0)
        return {"yaw": MotionResult(None, None, [c], {"relative": pb, "peak_power": 1.0})}
    text, level = _engine_verdict("pinocchio", results([1e-14] * 6, 1e-10))
    assert level == "ok" and "exact" in text
    text, level = _engine_verdict("pinocchio", results([0, 0, 0, 0, 2e-3, 0], 1e-10))
    assert level == "bad" and "2.0e-03" in text and "tau2" in text and "yaw" in text
    assert _power_verdict(results([0] * 6, 1e-10))[1] == "ok"
    assert _power_verdict(results([0] * 6, 1e-4))[1] == "bad"


def test_numbers_are_rounded_for_a_person():
    """number(): significant digits without float noise, round-off below the resolution of its
    column's peak shown as 0, nothing hidden without a peak."""
    from pp3rss.document import RESOLUTION, degrees, number
    assert number(119.99999999999999) == "120"
    assert number(2.331e-15, peak=1000.0) == "0" and number(-2.331e-15, peak=1000.0) == "0"
    assert number(2.331e-15) == "2.331e-15"                   # no peak: an error measure
    assert number(2e-6, peak=1000.0) == "2e-06"               # above 1e-9 of the peak: kept
    assert RESOLUTION == 1e-9 and number(0.9e-6, peak=1000.0) == "0"
    assert number(0.000123456) == "0.0001235" and number(12345.6) == "12346"
    assert number(9.99995) == "10" and number(1234567.0) == "1.235e+06"
    assert number(-0.0) == "0" and number(0.3) == "0.3" and number(2443.1505) == "2443"
    assert number(float("nan")) == "-" and number(None) == "-" and number(float("inf")) == "inf"
    assert number(0.12345678, 6) == "0.123457" and number(1e-5, 3) == "1e-05"
    v, u = degrees(0.6, "rad")
    assert u == "deg" and number(v) == "34.38"
    assert degrees(2.0, "rad/s^2")[1] == "deg/s^2" and degrees(3.0, "m/s") == (3.0, "m/s")
    assert degrees(None, "rad/s") == (None, "deg/s")
