"""The demo's report as one HTML page: the Markdown report that ``fleetform demo`` writes, rendered
by Python-Markdown (tables extension). Figures are not embedded: each image is shown from its
study's folder by a relative link (``NAME/errors.png``, loaded lazily) and every study links its
interactive ``NAME/report.html``, so the page stays a few tens of kB however many studies the demo
holds; keep it inside the demo folder (it works offline there)."""

from __future__ import annotations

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


def _link_images(body: str) -> str:
    """Images by relative link, loaded lazily, each wrapped in a link to the full-size file."""

    def repl(m: re.Match) -> str:
        src = html.unescape(m.group(2))
        if not re.match(r"^[\w\-./%]+\.png$", src):
            return m.group(0)
        tag = m.group(0).replace("<img ", '<img loading="lazy" ', 1)
        return f'<a href="{html.escape(src)}">{tag}</a>'

    return re.sub(r'<img[^>]*?\ssrc=("([^"]+)")[^>]*>', repl, body)


def write_demo_html(markdown_text: str, out_dir, path) -> Path:
    """Render ``markdown_text`` (paths relative to ``out_dir``, where ``path`` is written) to the
    HTML file ``path``, atomically; PNG figures are linked, not embedded (see the module doc)."""
    import markdown

    body = markdown.markdown(markdown_text, extensions=["tables"], output_format="html")
    body = _link_images(body)
    page = (
        '<!DOCTYPE html>\n<html lang="en"><head><meta charset="utf-8">'
        '<meta name="viewport" content="width=device-width, initial-scale=1">'
        f"<title>fleetform demo</title><style>{CSS}</style></head><body>\n{body}\n</body></html>\n"
    )
    return write_text(path, page)
