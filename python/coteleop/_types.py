"""The shape of a Python controller, for editors and type checkers."""

from __future__ import annotations

from typing import TYPE_CHECKING, Mapping, Protocol, Sequence, Union

if TYPE_CHECKING:
    import numpy as np
    import numpy.typing as npt

    from ._coteleop import ControlInput

    Torques = Union[npt.NDArray[np.float64], Sequence[float]]


class Controller(Protocol):
    """What ``Simulation.set_controller`` takes: any object with a
    ``control`` method. Optional members:

    - ``init(self, inp) -> None``: once, on the state when it is installed;
    - ``signals(self) -> dict | None``: the loop's signal port after each
      update, keys as ``Simulation.signals()`` (``x_m``, ``x_l``, ``x_d``,
      ``e_l``, ``x_s``, ``e_s``, ``e_m``, ...; a key left out is zero): the
      summary's locked, shape and master errors, the recording and
      ``coteleop plot``'s figures read it;
    - ``name: str`` (default: the class name), the summary's ``controller``;
    - ``needs_task_dynamics: bool`` (default True): M_x, C_x, G_x and Jbar
      computed at each update, and a singular task Jacobian stops the run
      (False: a joint-space law saves the work; they are None in ``inp``);
    - ``reads_channel: bool`` (default True): the scene's channel runs and
      ``inp.channel`` holds its delayed samples.

    Values returned (torques, signals) must be finite; a robot left out of
    the torques gets none.
    """

    def control(self, inp: "ControlInput") -> Mapping[str, "Torques"]:
        """The joint torques (N m or N, URDF joint order) of each robot by
        name for the coming control period; a robot left out gets none."""
        ...
