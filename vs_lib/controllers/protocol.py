"""The :class:`Controller` protocol: what the closed-loop runner needs of a controller.

Every controller of the workbook (:func:`vs_lib.controllers.make_controller`)
and any object of a user's with the same surface can fly a mission through
:func:`vs_lib.sim.run`. The runner calls ``reset`` once, then ``update`` at
every state tick (``scenario.state_sensor.rate_hz``), and logs
``diagnostics()`` every tick and ``events()`` at the end when a controller
offers them.
"""

from __future__ import annotations

from typing import Protocol, runtime_checkable

from vs_lib.vehicle.commands import CtbrCommand, VelocityCommand


@runtime_checkable
class Controller(Protocol):
    """A controller the runner can fly.

    Attributes
    ----------
    name : str
        Shown in the results.
    """

    name: str

    def reset(self, scenario) -> None:
        """Prepare a mission of ``scenario`` (a :class:`vs_lib.sim.Scenario`)."""

    def update(self, t: float, state_meas, image_meas) -> CtbrCommand | VelocityCommand:
        """The command at time ``t`` (s).

        Parameters
        ----------
        t : float
            Time, s.
        state_meas : vs_lib.sensing.StateMeasurement
            The state measurement of this tick (velocity, Euler angles, body rates).
        image_meas : vs_lib.sensing.ImageMeasurement or None
            The newest camera frame that arrived since the previous tick, or None.
        """


def check_controller(controller) -> None:
    """Raise ValueError naming what is missing when ``controller`` lacks ``reset`` or ``update``."""
    for attr in ("reset", "update"):
        if not callable(getattr(controller, attr, None)):
            raise ValueError(f"controller must be a name or an object with reset(scenario) and "
                             f"update(t, state_meas, image_meas); {type(controller).__name__} has no {attr}()")
