"""The demo's report as one self-contained HTML file (works offline): the Markdown report that
``fleetform demo`` writes, rendered by Python-Markdown (tables extension), with every figure it
shows embedded as a data URI and a link to each study's interactive ``report.html``."""

from __future__ import annotations

import base64
import html
import re
from pathlib import Path

from .._atomic import write_text

CSS = """
body { font: 15px/1.5 system-ui, sans-serif; max-width: 1100px; margin: 24px auto; padding: 0 20px; color: #1d2330; }
table { border-collapse: collapse; margin: 10px 0; font-size: 13px; }
th, td { border: 1px solid #d5d9e2; padding: 3px 8px; text-align: left; }
th { background: #f3f5f9; }
img { max-width: 100%; border: 1px solid #e3e6ec; border-radius: 4px; }
h2 { border-top: 1px solid #e3e6ec; padding-top: 18px; margin-top: 32px; }
code { background: #f3f5f9; padding: 0 3px; border-radius: 3px; }
"""


def _embed_images(body: str, base: Path) -> str:
    def repl(m: re.Match) -> str:
        src = html.unescape(m.group(2))
        path = base / src
        if not re.match(r"^[\w\-./%]+\.png$", src) or not path.is_file():
            return m.group(0)
        data = base64.b64encode(path.read_bytes()).decode("ascii")
        return f'{m.group(1)}"data:image/png;base64,{data}"'

    return re.sub(r'(<img[^>]*?\ssrc=)"([^"]+)"', repl, body)


def write_demo_html(markdown_text: str, out_dir, path) -> Path:
    """Render ``markdown_text`` (image paths relative to ``out_dir``) to the HTML file ``path``,
    atomically; PNG figures are embedded, links to files stay relative."""
    import markdown

    body = markdown.markdown(markdown_text, extensions=["tables"], output_format="html")
    body = _embed_images(body, Path(out_dir))
    page = (
        '<!DOCTYPE html>\n<html lang="en"><head><meta charset="utf-8">'
        '<meta name="viewport" content="width=device-width, initial-scale=1">'
        f"<title>fleetform demo</title><style>{CSS}</style></head><body>\n{body}\n</body></html>\n"
    )
    return write_text(path, page)
