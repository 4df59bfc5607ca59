"""What the report's writers share: matplotlib (Agg, imported on first use), PNG files,
number formatting and the Markdown and HTML tables.

A report is a list of blocks ``(kind, payload)`` that :func:`demcal.campaign.report.
write_report` renders twice: ``h1``/``h2``/``h3`` (a heading), ``banner``, ``p`` (text),
``table`` (``(head, rows)``), ``fig`` (``(name, fn, args)``: ``fn(*args, path)`` draws
and saves the PNG, returning its bytes) and ``img`` (``(name, path)`` of a PNG).
"""

from __future__ import annotations

import html
import io
from pathlib import Path

from .files import atomic_write


def plt():
    """matplotlib.pyplot on the Agg backend."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as pyplot

    return pyplot


def save_png(fig, path: Path) -> bytes:
    """Write ``fig`` to ``path`` (atomically) and close it; the PNG's bytes."""
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110, bbox_inches="tight")
    plt().close(fig)
    data = buf.getvalue()
    atomic_write(path, data)
    return data


def fmt(v, spec: str = ".4g") -> str:
    """``v`` formatted, or an empty cell for None (a NaN in the result file)."""
    return "" if v is None else format(v, spec)


def nan(v):
    """None (JSON's NaN) back to NaN, elementwise for lists."""
    if isinstance(v, list):
        return [nan(x) for x in v]
    return float("nan") if v is None else v


def md_table(head, rows) -> str:
    out = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    out += ["| " + " | ".join(str(c) for c in r) + " |" for r in rows]
    return "\n".join(out)


def html_table(head, rows) -> str:
    h = "".join(f"<th>{html.escape(str(c))}</th>" for c in head)
    b = "".join("<tr>" + "".join(f"<td>{html.escape(str(c))}</td>" for c in r) + "</tr>"
                for r in rows)
    return f"<table><thead><tr>{h}</tr></thead><tbody>{b}</tbody></table>"
