"""The output items of the widget panels: a figure as PNG, an error message, a table of metrics.

The panel base class, its control table and the binding of controls to a
configuration are in :mod:`vs_lib.widgets.panel`.

The panels put the output dicts into ``ipywidgets.Output.outputs`` directly, so
they render the same in a Jupyter kernel and headless (tests), and no pyplot
figure is left open.
"""

from __future__ import annotations

import base64
import html
import io

from matplotlib.figure import Figure

from vs_lib.sim.log import TIMEOUT


def png_output(fig: Figure, text: str) -> dict:
    """A ``display_data`` item with the figure as PNG (90 dpi) and ``text`` as its plain form."""
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=90)
    return {"output_type": "display_data",
            "data": {"image/png": base64.b64encode(buf.getvalue()).decode("ascii"), "text/plain": text},
            "metadata": {}}


def text_output(message: str) -> dict:
    """A ``display_data`` item showing ``message`` as red preformatted text (errors)."""
    return {"output_type": "display_data",
            "data": {"text/plain": message,
                     "text/html": f'<pre style="color:#a00000">{html.escape(message)}</pre>'},
            "metadata": {}}


def table_output(rows, key_width: int = 30) -> dict:
    """A ``display_data`` item with ``(name, value)`` string rows as an HTML table (and plain text)."""
    body = "".join(f"<tr><td style='padding-right:1.5em'>{html.escape(k)}</td><td>{html.escape(v)}</td></tr>"
                   for k, v in rows)
    plain = "\n".join(f"{k:<{key_width}s} {v}" for k, v in rows)
    return {"output_type": "display_data",
            "data": {"text/plain": plain, "text/html": f"<table style='font-family:monospace'>{body}</table>"},
            "metadata": {}}


def mission_rows(metrics: dict, t_max: float) -> list[tuple[str, str]]:
    """The rows every mission panel shows: how it ended, the inspected length and the feature errors."""
    if metrics["success"]:
        ended = "inspection complete"
    elif metrics["failure_reason"] == TIMEOUT:
        ended = f"time limit (a short run of {t_max:g} s)"
    else:
        ended = f"FAILED: {metrics['failure_reason']}"
    return [
        ("ended", ended),
        ("inspected length", f"{metrics['inspected_length_m']:.2f} m"),
        ("RMSE", f"theta {metrics['rmse_theta']:.4f} rad, r {metrics['rmse_r']:.4f}"),
        ("max |theta - pi/2|, max |r|", f"{metrics['max_abs_theta_err']:.4f} rad, {metrics['max_abs_r']:.4f}"),
    ]


def show_error(message_widget, output_widget, prefix: str, text: str) -> None:
    """Show an error in a panel: red in its status line (an ``HTML`` widget) and in its ``Output``."""
    message_widget.value = f'<span style="color:#a00000"><b>{html.escape(prefix)}:</b> {html.escape(text)}</span>'
    output_widget.outputs = (text_output(f"{prefix}: {text}"),)
