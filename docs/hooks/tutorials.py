"""MkDocs hook: execute the tutorials and make their pages, and the gallery.

Each tutorial is a notebook kept as text, ``docs/tutorials/NAME.md`` in jupytext's MyST format.
At every build it is executed with nbclient (a fresh kernel, in a fresh working directory, so
that it writes its files there as a user's run would), and a cell that raises fails the build
naming the tutorial and the cell.  Its page ``tutorials/NAME.md`` is then the notebook's
markdown and code with the outputs the run produced: text as text blocks, figures as PNG files
beside the page, and the 3D pages the tutorial showed (an ``<iframe src="FILE.html">`` of a file
it wrote) copied beside it.  ``tutorials/NAME.ipynb`` is the executed notebook, to download.
``gallery.md`` embeds every figure and 3D page of every tutorial.

Environment:

- ``PP3RSS_DOCS_QUICK=1`` is passed to the kernels: a tutorial may then use a shorter motion
  through the same code (the tests set it);
- ``PP3RSS_DOCS_EXECUTED=DIR``: take ``DIR/NAME.ipynb`` as the executed notebook when it exists
  instead of running it again (the tests execute each tutorial once, then build the site).
"""
from __future__ import annotations

import base64
import os
import re
import shutil
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
SOURCES = ROOT / "docs" / "tutorials"
TIMEOUT = 900                      # [s] per cell
ANSI = re.compile(r"\x1b\[[0-9;]*[A-Za-z]")
IFRAME = re.compile(r'(<iframe[^>]*\bsrc=")([^"/:]+\.html)(")')


def tutorials():
    """Paths of the tutorial sources (``docs/tutorials/*.md`` but the section's index)."""
    return sorted(p for p in SOURCES.glob("*.md") if p.name != "index.md")


def execute(path, workdir, quick=False):
    """The executed notebook (nbformat) of the tutorial ``path``, run with its working
    directory ``workdir``; a failing cell raises RuntimeError naming the tutorial and the cell."""
    import jupytext
    from nbclient import NotebookClient
    from nbclient.exceptions import CellExecutionError

    nb = jupytext.read(path, fmt="md:myst")
    env = dict(os.environ)
    # the tutorials' shell cells call `pp3rss`: the one installed beside this Python
    env["PATH"] = os.path.dirname(sys.executable) + os.pathsep + env.get("PATH", "")
    env["PP3RSS_DOCS_QUICK"] = "1" if quick else "0"
    env.pop("MPLBACKEND", None)        # the kernel's inline figures, whatever the caller set
    client = NotebookClient(nb, timeout=TIMEOUT, kernel_name="python3",
                            resources={"metadata": {"path": str(workdir)}})
    try:
        client.execute(env=env)
    except CellExecutionError as exc:
        raise RuntimeError(f"tutorial {path.name} failed:\n{exc}") from None
    return nb


def _text_block(text):
    text = ANSI.sub("", text).rstrip("\n")
    fence = "````" if "```" in text else "```"
    return f"{fence}text\n{text}\n{fence}\n"


def render(nb, name, workdir):
    """(markdown of the page, {path in the site: bytes}, gallery entries [(kind, path)]).

    ``workdir``: where the notebook ran (its 3D pages are taken from there)."""
    assets = f"assets/{name}"
    out, files, gallery = [], {}, []
    for cell in nb.cells:
        src = cell.source.rstrip()
        if cell.cell_type == "markdown":
            out.append(src + "\n")
            continue
        if cell.cell_type != "code" or not src:
            continue
        if src.startswith("%%bash"):
            out.append("```bash\n" + src.split("\n", 1)[1].strip("\n") + "\n```\n")
        else:
            out.append("```python\n" + src + "\n```\n")
        stream = []
        for o in cell.get("outputs", []):
            if o.output_type == "stream":
                stream.append(o.text)
                continue
            if stream:
                out.append(_text_block("".join(stream)))
                stream = []
            data = o.get("data", {})
            if "image/png" in data:
                fig = f"{assets}/figure-{len(files) + 1}.png"
                files[f"tutorials/{fig}"] = base64.b64decode(data["image/png"])
                out.append(f"![figure of the cell above]({fig})\n")
                gallery.append(("figure", f"tutorials/{fig}"))
            elif "text/html" in data:
                html = data["text/html"]

                def _copy(m):
                    page = Path(workdir) / m.group(2)
                    target = f"{assets}/{m.group(2)}"
                    files[f"tutorials/{target}"] = page.read_bytes()
                    gallery.append(("page", f"tutorials/{target}"))
                    return m.group(1) + target + m.group(3)

                out.append('<div class="output">' + IFRAME.sub(_copy, html) + "</div>\n")
            elif "text/plain" in data:
                out.append(_text_block(data["text/plain"]))
        if stream:
            out.append(_text_block("".join(stream)))
    download = (f'\n[Download this tutorial as a notebook]({name}.ipynb) (or its text source, '
                f'`docs/tutorials/{name}.md`, with `jupytext`).\n')
    md = "\n".join(out)
    # the download link after the title
    head, _, rest = md.partition("\n")
    return head + "\n" + download + rest, files, gallery


def _title(nb):
    for cell in nb.cells:
        if cell.cell_type == "markdown" and cell.source.startswith("# "):
            return cell.source.split("\n", 1)[0][2:].strip()
    return "?"


def gallery_markdown(entries):
    lines = ["# Gallery", "",
             "The figures and 3D pages the tutorials made when this site was built (each "
             "under its tutorial; drag a 3D page to orbit, the wheel zooms).", ""]
    for name, title, items in entries:
        if not items:
            continue
        lines += [f"## {title}", "", f"From [the tutorial](tutorials/{name}.md).", ""]
        for kind, path in items:
            if kind == "figure":
                lines.append(f"![a figure of {title}]({path}){{ width=\"640\" }}\n")
            else:
                lines.append(f'<iframe src="{path}" width="100%" height="520" loading="lazy" '
                             f'style="border: 0"></iframe>\n')
    return "\n".join(lines) + "\n"


def build(config, files):
    import nbformat
    from mkdocs.structure.files import File, InclusionLevel

    quick = os.environ.get("PP3RSS_DOCS_QUICK", "0") == "1"
    done = os.environ.get("PP3RSS_DOCS_EXECUTED")
    entries = []
    with tempfile.TemporaryDirectory(prefix="pp3rss-docs-") as tmp:
        for path in tutorials():
            name = path.stem
            workdir = Path(done) / name if done else Path(tmp) / name
            executed = Path(done) / f"{name}.ipynb" if done else None
            if executed is not None and executed.exists():
                nb = nbformat.read(executed, as_version=4)
            else:
                shutil.rmtree(workdir, ignore_errors=True)
                workdir.mkdir(parents=True)
                nb = execute(path, workdir, quick=quick)
            md, assets, gallery = render(nb, name, workdir)
            old = files.get_file_from_path(f"tutorials/{name}.md")
            if old is not None:
                files.remove(old)
            files.append(File.generated(config, f"tutorials/{name}.md", content=md,
                                        inclusion=InclusionLevel.INCLUDED))
            files.append(File.generated(config, f"tutorials/{name}.ipynb",
                                        content=nbformat.writes(nb)))
            for target, data in assets.items():
                files.append(File.generated(config, target, content=data))
            entries.append((name, _title(nb), gallery))
    files.append(File.generated(config, "gallery.md", content=gallery_markdown(entries)))
    return files


def on_files(files, config):
    return build(config, files)
