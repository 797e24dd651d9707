"""A small document model for reports: an ordered list of blocks, and its renderers.

A report is built once as a :class:`Document` (headings, paragraphs, verdicts, tables, figures,
code blocks, raw passages) and rendered from these blocks by :func:`to_markdown` (``report.md``)
and :func:`to_html` (``index.html``), so that both formats say the same thing.

Text conventions:

- :class:`Paragraph`, :class:`Verdict` and :class:`Heading` text is *inline text*: plain text
  in which only ``**bold**``, ```code``` and ``[text](relative/link)`` are markup.  The
  markdown renderer writes it as is; the HTML renderer escapes it and translates those three.
- :class:`Table` cells are *plain text*, never markup: the markdown renderer escapes ``|``
  (as ``\\|``) so that a cell such as ``peak |Q|`` cannot split a row; the HTML renderer
  escapes ``<``, ``>`` and ``&``.
- :class:`Figure` paths are relative to the report folder (POSIX separators).
- :class:`Raw` holds a passage per format (``markdown``, ``html``); a renderer writes its own
  one verbatim and skips the block when that one is empty.

Numbers a person reads go through :func:`number` (significant digits, round-off shown as 0);
the files a report writes beside its document keep full precision.
"""
from __future__ import annotations

import html as _html
import math
import re
from dataclasses import dataclass, field

#: :func:`number` shows as 0 what is below this fraction of its column's peak: double-precision
#: round-off of the model sits near 1e-15..1e-12 of the values it comes from, anything a
#: design depends on is far above 1e-9 of the largest value beside it.
RESOLUTION = 1e-9


def number(x, digits=4, peak=None, resolution=RESOLUTION):
    """``x`` as text for a person: ``digits`` significant digits, trailing zeros dropped, fixed
    notation from 1e-4 to 1e6 and scientific outside (119.99999999999999 -> '120', 0.000123456
    -> '0.0001235', 2.331e-15 -> '2.331e-15'); '0' where ``peak`` is given and |x| <
    ``resolution`` * |peak| (round-off beside the largest value of its column: 2.331e-15 with
    peak 1000 -> '0'); None and NaN -> '-'; infinities -> 'inf', '-inf'."""
    if x is None:
        return "-"
    x = float(x)
    if math.isnan(x):
        return "-"
    if math.isinf(x):
        return "inf" if x > 0 else "-inf"
    if x == 0 or (peak is not None and abs(x) < resolution * abs(float(peak))):
        return "0"
    e = math.floor(math.log10(abs(float(f"{x:.{digits - 1}e}"))))   # after rounding: 9.9999 -> 1
    if -4 <= e < 6:
        s = f"{x:.{max(digits - 1 - e, 0)}f}"
        if "." in s:
            s = s.rstrip("0").rstrip(".")
    else:
        mant, exp = f"{x:.{digits - 1}e}".split("e")
        if "." in mant:
            mant = mant.rstrip("0").rstrip(".")
        s = f"{mant}e{exp}"
    return "0" if s in ("-0", "0") else s


#: rad -> deg, for what a person reads (files stay in radians)
DEG = 180.0 / math.pi


def degrees(value, unit):
    """(value, unit) with an angle unit (``rad``, ``rad/s``, ``rad/s^2``) in degrees (``deg``,
    ``deg/s``, ``deg/s^2``); other units, and a value None, unchanged."""
    if unit.startswith("rad"):
        return (None if value is None else value * DEG), "deg" + unit[3:]
    return value, unit


@dataclass
class Heading:
    """A section title; ``level`` 1 is the document's title."""
    text: str
    level: int = 2


@dataclass
class Paragraph:
    """A paragraph of inline text (``**bold**`` and ```code``` only)."""
    text: str


@dataclass
class Verdict:
    """What to conclude from a section, in one line of inline text, placed before its details.
    ``level``: ``ok`` (the check passes), ``warn`` (look closer), ``bad`` (it fails) or
    ``info`` (a finding, no pass/fail)."""
    text: str
    level: str = "info"

    def __post_init__(self):
        if self.level not in ("ok", "warn", "bad", "info"):
            raise ValueError(f"verdict level must be ok, warn, bad or info, got {self.level!r}")


@dataclass
class Table:
    """A table: ``header`` (ncol,) and ``rows`` (nrow, ncol) of plain-text cells."""
    header: list
    rows: list = field(default_factory=list)

    def __post_init__(self):
        self.header = [str(c) for c in self.header]
        self.rows = [[str(c) for c in r] for r in self.rows]
        for k, r in enumerate(self.rows):
            if len(r) != len(self.header):
                raise ValueError(f"table row {k} has {len(r)} cells, the header "
                                 f"{len(self.header)}")


@dataclass
class Figure:
    """An image file of the report folder, ``path`` relative to it, with its caption."""
    path: str
    caption: str


@dataclass
class Code:
    """A literal block (``lang`` names its language for highlighting, e.g. ``toml``)."""
    text: str
    lang: str = ""


@dataclass
class Raw:
    """A passage written verbatim, one version per format (empty: skipped in that format)."""
    markdown: str = ""
    html: str = ""


class Document(list):
    """An ordered list of blocks, with one appending method per block type."""

    def heading(self, text, level=2):
        self.append(Heading(text, level))

    def paragraph(self, text):
        self.append(Paragraph(text))

    def verdict(self, text, level="info"):
        self.append(Verdict(text, level))

    def table(self, header, rows):
        self.append(Table(header, rows))

    def figure(self, path, caption):
        self.append(Figure(str(path), caption))

    def code(self, text, lang=""):
        self.append(Code(text, lang))

    def raw(self, markdown="", html=""):
        self.append(Raw(markdown, html))

    @property
    def title(self):
        """Text of the first level-1 heading ('' if there is none)."""
        return next((b.text for b in self if isinstance(b, Heading) and b.level == 1), "")


# --- markdown -----------------------------------------------------------------------------------

def md_cell(text):
    """A plain-text table cell for a markdown table: ``|`` escaped, line breaks as spaces."""
    return str(text).replace("\\", "\\\\").replace("|", "\\|").replace("\n", " ")


def _md_row(cells):
    # an empty cell is written '| |'
    return "|" + "|".join(f" {md_cell(c)} " if str(c) else " " for c in cells) + "|"


def _md_block(b):
    if isinstance(b, Heading):
        return "#" * b.level + " " + b.text
    if isinstance(b, Paragraph):
        return b.text
    if isinstance(b, Verdict):
        return f"> **Verdict:** {b.text}"
    if isinstance(b, Table):
        lines = [_md_row(b.header), "|" + "---|" * len(b.header)]
        lines += [_md_row(r) for r in b.rows]
        return "\n".join(lines)
    if isinstance(b, Figure):
        return f"![{b.caption}]({b.path})"
    if isinstance(b, Code):
        body = b.text if b.text.endswith("\n") else b.text + "\n"
        return f"```{b.lang}\n{body}```"
    if isinstance(b, Raw):
        return b.markdown.rstrip("\n") or None
    raise TypeError(f"not a document block: {b!r}")


def to_markdown(doc):
    """The document as markdown: blocks separated by one blank line, ending in a newline."""
    parts = [p for p in (_md_block(b) for b in doc) if p is not None]
    return "\n\n".join(parts) + "\n"


# --- HTML ---------------------------------------------------------------------------------------

_INLINE = re.compile(r"\*\*(.+?)\*\*|`([^`]+)`|\[([^\]]+)\]\(([^)\s]+)\)")

#: The page's style sheet (no external fonts or files: the page is read offline).
CSS = """
body { font: 15px/1.5 system-ui, -apple-system, "Segoe UI", Roboto, sans-serif; color: #1d2330;
  max-width: 1180px; margin: 0 auto; padding: 0 20px 60px; background: #fff; }
h1 { font-size: 26px; margin: 24px 0 8px; }
h2 { font-size: 20px; margin: 36px 0 8px; border-bottom: 1px solid #d5d9e0; padding-bottom: 4px; }
h3 { font-size: 16px; margin: 24px 0 6px; }
nav { font-size: 13px; background: #f6f7f9; border: 1px solid #e3e6eb; border-radius: 6px;
  padding: 6px 14px; }
nav a { margin-right: 14px; white-space: nowrap; }
.verdict { border-left: 5px solid #8a93a3; background: #f4f6f9; padding: 7px 12px; margin: 10px 0;
  border-radius: 0 6px 6px 0; }
.verdict.ok { border-color: #2e9d4a; background: #eef8f0; }
.verdict.warn { border-color: #e0a100; background: #fdf7e6; }
.verdict.bad { border-color: #c62828; background: #fcecec; }
.table-wrap { overflow-x: auto; margin: 8px 0 14px; }
table { border-collapse: collapse; font-size: 13px; }
th, td { border: 1px solid #d5d9e0; padding: 3px 8px; }
th { background: #f0f2f5; text-align: left; }
td.num { text-align: right; font-family: ui-monospace, SFMono-Regular, Menlo, monospace;
  white-space: nowrap; }
figure { margin: 10px 0 18px; }
figure img { max-width: 100%; height: auto; border: 1px solid #e3e6eb; }
figcaption { font-size: 13px; color: #5b6475; }
pre { background: #f6f7f9; border: 1px solid #e3e6eb; padding: 8px 12px; overflow-x: auto;
  font-size: 12.5px; }
code { font-family: ui-monospace, SFMono-Regular, Menlo, monospace; font-size: 92%; }
iframe.viewer { width: 100%; height: 620px; border: 1px solid #d5d9e0; border-radius: 6px; }
"""


def inline_html(text):
    """Inline text (``**bold**``, ```code```, ``[text](link)``) as escaped HTML."""
    out, pos = [], 0
    esc = lambda s: _html.escape(s, quote=False)  # noqa: E731
    for m in _INLINE.finditer(text):
        out.append(esc(text[pos:m.start()]))
        if m.group(1) is not None:
            out.append(f"<strong>{esc(m.group(1))}</strong>")
        elif m.group(2) is not None:
            out.append(f"<code>{esc(m.group(2))}</code>")
        else:
            out.append(f'<a href="{_html.escape(m.group(4))}">{esc(m.group(3))}</a>')
        pos = m.end()
    out.append(esc(text[pos:]))
    return "".join(out)


def slug(text):
    """An HTML id for a heading: lower case, words joined by '-'."""
    return re.sub(r"[^a-z0-9]+", "-", text.lower()).strip("-") or "section"


_NUMBER = re.compile(r"^[-+]?(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?$|^-$")


def _html_block(b, ids):
    if isinstance(b, Heading):
        ident = slug(b.text)
        while ident in ids:
            ident += "-"
        ids.add(ident)
        return f'<h{b.level} id="{ident}">{inline_html(b.text)}</h{b.level}>'
    if isinstance(b, Paragraph):
        return f"<p>{inline_html(b.text)}</p>"
    if isinstance(b, Verdict):
        return (f'<p class="verdict {b.level}"><strong>Verdict:</strong> '
                f"{inline_html(b.text)}</p>")
    if isinstance(b, Table):
        def cell(c, tag):
            cls = ' class="num"' if tag == "td" and _NUMBER.match(c.strip()) else ""
            return f"<{tag}{cls}>{_html.escape(c, quote=False)}</{tag}>"
        head = "<tr>" + "".join(cell(c, "th") for c in b.header) + "</tr>"
        body = "\n".join("<tr>" + "".join(cell(c, "td") for c in r) + "</tr>" for r in b.rows)
        return (f'<div class="table-wrap"><table>\n<thead>{head}</thead>\n<tbody>\n{body}\n'
                "</tbody>\n</table></div>")
    if isinstance(b, Figure):
        src, cap = _html.escape(b.path), _html.escape(b.caption, quote=False)
        return (f'<figure><img src="{src}" alt="{_html.escape(b.caption)}">'
                f"<figcaption>{cap}</figcaption></figure>")
    if isinstance(b, Code):
        lang = f' class="language-{_html.escape(b.lang)}"' if b.lang else ""
        return f"<pre><code{lang}>{_html.escape(b.text, quote=False)}</code></pre>"
    if isinstance(b, Raw):
        return b.html or None
    raise TypeError(f"not a document block: {b!r}")


def to_html(doc, title=None):
    """The document as one HTML page (UTF-8, its own style sheet, nothing fetched; figures and
    links are relative to the page's folder).  Level-2 headings are listed in a contents bar."""
    ids = set()
    parts = [p for p in (_html_block(b, ids) for b in doc) if p is not None]
    heads = [(slug(b.text), b.text) for b in doc if isinstance(b, Heading) and b.level == 2]
    nav = ""
    if heads:
        seen, links = set(), []
        for ident, text in heads:
            while ident in seen:
                ident += "-"
            seen.add(ident)
            links.append(f'<a href="#{ident}">{inline_html(text)}</a>')
        nav = "<nav>" + " ".join(links) + "</nav>"
    body = "\n".join(parts)
    if nav:          # after the title and its first paragraph
        first_h2 = body.find("<h2")
        body = body[:first_h2] + nav + "\n" + body[first_h2:] if first_h2 >= 0 else body
    title = _html.escape(title if title is not None else doc.title or "report")
    return ("<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n"
            "<meta name=\"viewport\" content=\"width=device-width, initial-scale=1\">\n"
            f"<title>{title}</title>\n<style>{CSS}</style>\n</head>\n<body>\n{body}\n"
            "</body>\n</html>\n")
