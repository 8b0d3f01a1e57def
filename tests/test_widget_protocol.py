"""The studio through the Jupyter widget protocol, as JupyterLab drives it: a real kernel, a comm message
that moves a slider, and the kernel's state updates of the panel's Output coming back on iopub."""

from __future__ import annotations

import queue

import pytest

jupyter_client = pytest.importorskip("jupyter_client")

SETUP = """
from vs_lib.sim import scenarios
from vs_lib.widgets import studio as ws
from vs_lib.world.pipeline import Pipeline
sc = scenarios.paper_sim(pipeline=Pipeline.straight(10.0, 1.5), start_lateral=0.3, t_max=3.0)
panel = ws.MissionPanel(ws.StudioConfig(method="eskf-vmpc", scenario=sc))
display(panel.widget)
slider_id = panel.controls["phi_r"].model_id
output_id = panel.output.model_id
"""


def _execute(kc, code, timeout=120):
    msg_id = kc.execute(code)
    reply = kc.get_shell_msg(timeout=timeout)
    while reply["parent_header"].get("msg_id") != msg_id:
        reply = kc.get_shell_msg(timeout=timeout)
    assert reply["content"]["status"] == "ok", reply["content"]
    return reply


def _value(kc, expr):
    kc.execute(f"print(repr({expr}))")
    while True:
        msg = kc.get_iopub_msg(timeout=60)
        if msg["msg_type"] == "stream" and msg["content"]["name"] == "stdout":
            return msg["content"]["text"].strip()
        if msg["msg_type"] == "error":
            raise AssertionError(msg["content"])


def _drain(kc):
    msgs = []
    while True:
        try:
            msgs.append(kc.get_iopub_msg(timeout=1.0))
        except queue.Empty:
            return msgs


def _move_slider(kc, model_id, value):
    """Send what JupyterLab sends when the user releases a slider at ``value``."""
    kc.shell_channel.send(kc.session.msg("comm_msg", {
        "comm_id": model_id, "data": {"method": "update", "state": {"value": value}, "buffer_paths": []}}))


def _output_updates(kc, output_id, max_polls):
    """The ``outputs`` states the kernel sends for the Output widget, polling iopub once a second
    until a quiet second follows the first update (or ``max_polls`` run out)."""
    updates = []
    for _ in range(max_polls):
        try:
            m = kc.get_iopub_msg(timeout=1.0)
        except queue.Empty:
            if updates:
                break
            continue
        if m["msg_type"] == "comm_msg" and m["content"]["comm_id"] == output_id:
            state = m["content"]["data"].get("state", {})
            if "outputs" in state:
                updates.append(state["outputs"])
    return updates


@pytest.fixture(scope="module")
def kernel():
    km, kc = jupyter_client.manager.start_new_kernel(kernel_name="python3")
    try:
        yield kc
    finally:
        kc.stop_channels()
        km.shutdown_kernel(now=True)


def test_a_front_end_slider_message_reruns_the_panel_and_redraws(kernel):
    kc = kernel
    _execute(kc, SETUP)
    opened = [m for m in _drain(kc) if m["msg_type"] == "comm_open"]
    assert opened, "the panel's widget models were not opened on the front end"
    slider_id = _value(kc, "slider_id").strip("'")
    output_id = _value(kc, "output_id").strip("'")
    assert _value(kc, "panel.n_runs") == "1"
    _drain(kc)
    # what JupyterLab sends when the user releases the phi_r slider at 0.3
    _move_slider(kc, slider_id, 0.3)
    updates = _output_updates(kc, output_id, max_polls=600)   # up to ~10 min; the run takes seconds
    assert updates, "the panel's Output was never updated on the front end"
    kinds = [set(o["data"]) for o in updates[-1]]
    assert "image/png" in kinds[0] and "text/html" in kinds[1]     # the new figure and the metrics table
    assert _value(kc, "panel.n_runs") == "2"
    assert _value(kc, "panel.config.vmpc.phi[1]") == "0.3"
    # an invalid value from the front end shows its error in the panel
    _drain(kc)
    _move_slider(kc, _value(kc, "panel.controls['camera_hz'].model_id").strip("'"), 120.0)
    texts = [o["data"].get("text/plain", "") for outs in _output_updates(kc, output_id, max_polls=60) for o in outs]
    assert any("camera_sensor.rate_hz" in t for t in texts), texts
