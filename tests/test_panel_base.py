"""The panel base class (vs_lib.widgets.panel) on a small panel of its own, headless: a table builds the
controls it declares, a control writes its value at its path and nowhere else, a ValueError is shown as a
named error in the panel, and every panel of vs_lib.widgets is such a panel built from its table."""

from __future__ import annotations

import dataclasses
import importlib
import inspect
import pkgutil

import ipywidgets as ipw
import pytest

import vs_lib.widgets
from vs_lib.sim import scenarios
from vs_lib.widgets.panel import Control, Panel, get_path, replace_path, replace_paths
from vs_lib.world.pipeline import Pipeline


@dataclasses.dataclass(frozen=True)
class Gains:
    k: tuple = (1.0, 2.0)
    rate: float = 10.0

    def __post_init__(self):
        if not 0 < self.k[0] <= self.k[1]:
            raise ValueError(f"Gains.k must be increasing and > 0, got {self.k}")
        if not self.rate <= 50.0:
            raise ValueError(f"Gains.rate must be <= 50, got {self.rate}")


@dataclasses.dataclass(frozen=True)
class Toy:
    gains: Gains = Gains()
    n: int = 3
    mode: str = "fly"
    on: bool = False
    scale: float = 1.0
    band: tuple = (0.0, 0.0)


TABLE = (
    Control("k0", "first gain", "float", "gains.k[0]", (-1.0, 5.0, 0.25), unit="1/s"),
    Control("k1", "second gain", "float", "gains.k[1]", (-1.0, 5.0, 0.25), unit="1/s"),
    Control("rate", "rate", "float", "gains.rate", (1.0, 100.0, 1.0), unit="Hz", readout=".0f"),
    Control("n", "steps", "int", "n", (0, 9, 1)),
    Control("scale", "a long label that must be shown in full", "log", "scale", (-2, 2, 0.5)),
    Control("mode", "mode", "choice", "mode", ("fly", "refuse")),
    Control("on", "switch", "toggle", "on", tooltip="on or off"),
    Control("width", "band width", "float", ("band[0]", "band[1]"), (0.5, 4.0, 0.5), initial=2.0,
            to_config=lambda v: 0.5 * float(v), enabled_by=("on", (True,))),
    Control("t", "view time", "float", None, (0.0, 1.0, 0.1), unit="s", initial=0.0),
)


class ToyPanel(Panel):
    """Runs ``n * scale`` (refusing ``mode == "refuse"``) and draws it as text."""

    error_prefix = "Cannot toy"

    def __init__(self, base=Toy(), table=TABLE, run=True):
        self.n_draws = 0
        self.runs = []
        super().__init__(base, table, run=run)

    def run(self, config):
        if config.mode == "refuse":
            raise ValueError("this mode refuses to run")
        self.runs.append(config)
        return config.n * config.scale

    def redraw(self):
        self.n_draws += 1
        self.output.outputs = ({"output_type": "display_data", "metadata": {},
                                "data": {"text/plain": f"figure of {self.result} at t = {self.controls['t'].value}"}},)


def _paths(obj, prefix=""):
    """Every leaf field path of a nested dataclass, with its value."""
    out = {}
    for f in dataclasses.fields(obj):
        value = getattr(obj, f.name)
        if dataclasses.is_dataclass(value):
            out.update(_paths(value, f"{prefix}{f.name}."))
        else:
            out[prefix + f.name] = value
    return out


def test_the_table_builds_the_declared_controls():
    p = ToyPanel(run=False)
    c = p.controls
    assert list(c) == [row.key for row in TABLE] and p.sliders is c
    assert isinstance(c["k0"], ipw.FloatSlider) and (c["k0"].min, c["k0"].max, c["k0"].step) == (-1.0, 5.0, 0.25)
    assert c["k0"].value == 1.0 and c["k1"].value == 2.0          # read at their paths of the base configuration
    assert c["rate"].readout_format == ".0f" and c["rate"].value == 10.0
    assert isinstance(c["n"], ipw.IntSlider) and (c["n"].min, c["n"].max, c["n"].value) == (0, 9, 3)
    assert isinstance(c["scale"], ipw.FloatLogSlider) and (c["scale"].min, c["scale"].max) == (-2, 2)
    assert c["scale"].value == pytest.approx(1.0)
    assert isinstance(c["mode"], ipw.Dropdown) and c["mode"].options == ("fly", "refuse")
    assert isinstance(c["on"], ipw.Checkbox) and c["on"].value is False
    assert c["width"].value == 2.0 and c["width"].disabled           # a declared initial value; off until "on"
    assert all(not w.continuous_update for w in c.values() if hasattr(w, "continuous_update"))
    # labels with their units, in a column as wide as the longest one
    grid = p.widget.children[0]
    labels = [w for w in grid.children if isinstance(w, ipw.Label)]
    assert [w.value for w in labels] == [row.description for row in TABLE]
    assert labels[0].value == "first gain (1/s)" and labels[6].tooltip == "on or off"
    assert grid.layout.grid_template_columns.startswith("max-content")
    assert p.config is None and p.result is None and p.n_runs == 0


def test_a_control_writes_its_path_and_nothing_else():
    p = ToyPanel()
    first = _paths(p.config)
    for key, value, path, expected in [("k1", 3.0, "gains.k", (1.0, 3.0)), ("rate", 20.0, "gains.rate", 20.0),
                                       ("n", 5, "n", 5), ("scale", 10.0, "scale", pytest.approx(10.0)),
                                       ("on", True, "on", True), ("width", 3.0, "band", (1.5, 1.5))]:
        before = _paths(p.config)
        p.controls[key].value = value                  # what a front-end change does: observed, runs
        after = _paths(p.config)
        assert after[path] == expected, key
        changed = {k for k in after if after[k] != before[k]}
        assert changed == ({path, "band"} if key == "on" else {path}), key   # "on" lets "width" apply
    assert p.n_runs == 7 and p.result == pytest.approx(50.0)
    assert type(p.config.n) is int and type(p.config.gains.rate) is float
    # the control with two paths and its own conversion applies only while "on" is set
    p.controls["on"].value = False
    assert p.controls["width"].disabled and p.config.band == (0.0, 0.0) and p.config.gains.k == (1.0, 3.0)
    assert _paths(p.config).keys() == first.keys()


def test_the_whole_configuration_is_validated_at_once():
    p = ToyPanel()
    # both gains above the old second one: one at a time the first would break k[0] <= k[1]
    with p.quietly():
        p.controls["k0"].value = 4.0
    p.controls["k1"].value = 4.5
    assert p.error is None and p.config.gains.k == (4.0, 4.5)
    with pytest.raises(ValueError, match="increasing"):
        replace_path(replace_path(Toy(), "gains.k[1]", 4.5), "gains.k[0]", 5.0)
    assert replace_paths(Toy(), {"gains.k[0]": 4.0, "gains.k[1]": 4.5}).gains.k == (4.0, 4.5)


def test_a_value_error_is_shown_named_and_the_panel_recovers():
    p = ToyPanel()
    draws, result = p.n_draws, p.result
    assert p.output.outputs[0]["data"]["text/plain"] == "figure of 3.0 at t = 0.0"
    p.controls["mode"].value = "refuse"                # the run raises
    assert p.update() is None
    assert p.error == "this mode refuses to run" and p.result is None and p.config.mode == "refuse"
    assert "<b>Cannot toy:</b> this mode refuses to run" in p.message.value
    (out,) = p.output.outputs
    assert out["data"]["text/plain"] == "Cannot toy: this mode refuses to run"
    assert p.n_draws == draws and p.n_runs == 1      # nothing redrawn over the message
    p.controls["rate"].value = 80.0                  # the configuration refuses: the parameter's message
    assert p.config is None and "Gains.rate must be <= 50" in p.error and "Cannot toy" in p.message.value
    p.controls["t"].value = 0.5                      # a view control does not redraw a failed run
    assert p.n_draws == draws
    p.controls["rate"].value = 20.0
    p.controls["mode"].value = "fly"
    assert p.error is None and p.result == result and p.n_draws == draws + 1
    assert p.output.outputs[0]["data"]["text/plain"] == "figure of 3.0 at t = 0.5"


def test_a_view_control_redraws_without_running():
    p = ToyPanel()
    runs, draws = len(p.runs), p.n_draws
    p.controls["t"].value = 0.7
    assert len(p.runs) == runs and p.n_draws == draws + 1
    assert p.output.outputs[0]["data"]["text/plain"].endswith("t = 0.7")
    with p.quietly():                                # values set from code run nothing
        p.controls["n"].value = 7
        p.controls["t"].value = 0.2
    assert len(p.runs) == runs and p.n_draws == draws + 1


def test_a_panel_that_runs_on_demand():
    class OnDemand(ToyPanel):
        runs_on_change = False

    p = OnDemand()
    p.controls["n"].value = 8
    assert p.config.n == 3 and p.n_runs == 1
    assert p.update() == 8.0 and p.config.n == 8


def test_bad_tables_and_paths_are_refused():
    with pytest.raises(ValueError, match="kind must be one of"):
        Control("x", "x", "knob", "n")
    with pytest.raises(ValueError, match="needs limits"):
        Control("x", "x", "float", "n", (0.0, 1.0))
    with pytest.raises(ValueError, match="needs an initial value"):
        Control("x", "x", "float", None, (0.0, 1.0, 0.1))
    with pytest.raises(ValueError, match="two controls are called 'n'"):
        ToyPanel(table=(*TABLE, Control("n", "n", "int", "n", (0, 9, 1))), run=False)
    with pytest.raises(ValueError, match="both set 'gains.rate'"):
        ToyPanel(table=(*TABLE, Control("r2", "r2", "float", "gains.rate", (0.0, 9.0, 1.0))), run=False)
    with pytest.raises(ValueError, match="has no field 'nope'"):
        replace_path(Toy(), "gains.nope", 1.0)
    with pytest.raises(ValueError, match="set both whole and in parts"):
        replace_paths(Toy(), {"gains.k": (1.0, 2.0), "gains.k[0]": 1.0})
    with pytest.raises(ValueError, match=r"has 2 elements, no \[2\]"):
        replace_path(Toy(), "gains.k[2]", 1.0)
    assert get_path(Toy(), "gains.k[1]") == 2.0


def _panel_classes():
    classes = []
    for info in pkgutil.iter_modules(vs_lib.widgets.__path__):
        module = importlib.import_module(f"vs_lib.widgets.{info.name}")
        classes += [c for _, c in inspect.getmembers(module, inspect.isclass)
                    if c.__module__ == module.__name__ and (c.__name__.endswith("Panel") or hasattr(c, "redraw"))]
    return classes


def test_every_panel_of_vs_lib_widgets_is_a_panel():
    classes = _panel_classes()
    names = {c.__name__ for c in classes}
    assert {"CameraPanel", "SimulatorPanel", "BaselinePanel", "EskfPanel", "VmpcPanel", "VisionPanel",
            "MissionPanel", "ComparePanel"} <= names
    assert all(issubclass(c, Panel) for c in classes), [c.__name__ for c in classes if not issubclass(c, Panel)]


def _value_widgets(widget):
    if isinstance(widget, (ipw.FloatSlider, ipw.IntSlider, ipw.FloatLogSlider, ipw.Dropdown, ipw.Checkbox,
                           ipw.ToggleButton)):
        yield widget
    for child in getattr(widget, "children", ()):
        yield from _value_widgets(child)


def test_every_control_on_screen_comes_from_a_table():
    w = vs_lib.widgets
    short = scenarios.paper_sim(pipeline=Pipeline.straight(10.0, 1.5), t_max=2.0)
    panels = [w.camera.CameraPanel(), w.simulator.SimulatorPanel(base=short, t_max=2.0, run=False),
              w.control.BaselinePanel(run=False), w.estimation.EskfPanel(run=False), w.vmpc.VmpcPanel(run=False),
              w.vision.VisionPanel(run=False), w.studio.MissionPanel(run=False), w.studio.ComparePanel(run=False)]
    for p in panels:
        declared = [p.controls] + [side.controls for side in (getattr(p, "a", None), getattr(p, "b", None)) if side]
        built = {id(widget) for controls in declared for widget in controls.values()}
        shown = list(_value_widgets(p.widget))
        assert shown and {id(x) for x in shown} == built, type(p).__name__
        assert set(p.controls) == set(p.table)
