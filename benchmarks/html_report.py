"""``report.html``: the report as one self-contained page, to share or to open offline.

The page is ``report.md`` rendered by markdown-it-py (CommonMark with tables), with every figure
embedded as a base64 PNG and the style inline: no file beside it, no network (no CDN, no web
font, no script).
"""

from __future__ import annotations

import base64
import html
import re
from pathlib import Path

from hfv_gym.util.atomic import atomic_write

STYLE = """
body { font-family: system-ui, -apple-system, "Segoe UI", Roboto, sans-serif; margin: 2em auto;
       max-width: 1200px; padding: 0 1em; color: #1b1f23; line-height: 1.45; }
h1 { border-bottom: 2px solid #d0d7de; padding-bottom: .3em; }
h2 { border-bottom: 1px solid #d0d7de; padding-bottom: .2em; margin-top: 1.8em; }
table { border-collapse: collapse; margin: 1em 0; font-size: 13px; display: block;
        overflow-x: auto; }
th, td { border: 1px solid #d0d7de; padding: 4px 8px; text-align: left; white-space: nowrap; }
th { background: #f6f8fa; }
tr:nth-child(even) td { background: #fbfcfd; }
code { background: #f6f8fa; padding: 1px 4px; border-radius: 3px; font-size: 90%; }
img { max-width: 100%; border: 1px solid #d0d7de; }
"""

_IMAGE = re.compile(r'<img src="([^"]+)"')


def markdown_to_html(text: str, title: str = "hfv-gym benchmark report") -> str:
    """A whole HTML document from Markdown text (figures still linked, not embedded)."""
    from markdown_it import MarkdownIt

    body = MarkdownIt("commonmark", {"html": False}).enable("table").render(text)
    return (
        '<!DOCTYPE html>\n<html lang="en">\n<head>\n<meta charset="utf-8">\n'
        f"<title>{html.escape(title)}</title>\n<style>{STYLE}</style>\n</head>\n"
        f"<body>\n{body}</body>\n</html>\n"
    )


def embed_images(page: str, folder: Path) -> str:
    """Replace every ``<img src="relative.png">`` by the PNG's bytes as a data URI; ValueError
    naming an image that is not a file of ``folder``."""

    def inline(match: re.Match) -> str:
        src = match.group(1)
        path = Path(folder) / html.unescape(src)
        if not path.is_file():
            raise ValueError(f"report image {src!r} is not a file in {folder}")
        data = base64.b64encode(path.read_bytes()).decode("ascii")
        return f'<img src="data:image/png;base64,{data}"'

    return _IMAGE.sub(inline, page)


def write_html(path: Path, markdown_text: str, folder: Path) -> None:
    """Write ``report.html`` from the report's Markdown, figures of ``folder`` embedded."""
    page = embed_images(markdown_to_html(markdown_text), folder)
    atomic_write(Path(path), page.encode("utf-8"))
