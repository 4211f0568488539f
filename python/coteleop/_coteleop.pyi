"""Type stubs of coteleop's compiled module (re-exported by ``coteleop``)."""

from __future__ import annotations

import os
from pathlib import Path
from types import TracebackType
from typing import Any, Dict, List, Mapping, Optional, Sequence, Tuple, Type, Union, final

import numpy as np
import numpy.typing as npt

from ._types import Controller

__version__: str

__all__ = [
    "ChannelSamples",
    "ControlInput",
    "RobotState",
    "SceneError",
    "Simulation",
    "SimulationError",
    "StudyError",
    "Task",
    "__version__",
    "read_recording_raw",
    "sweep",
]

_Vector = npt.NDArray[np.float64]
_Matrix = npt.NDArray[np.float64]
_Torques = Union[_Vector, Sequence[float]]
_StrPath = Union[str, "os.PathLike[str]"]

class SceneError(ValueError):
    """A scene (or a ``set`` override) that cannot be used. The message is
    the CLI's: every error at once, one per line, each naming the file, the
    line, the column and the field, and how to fix it."""

class SimulationError(RuntimeError):
    """A run that cannot go on: the physics diverged, or the controller met
    a state it cannot handle. The simulation stays readable (its state,
    signals and summary up to the last good step); it cannot step again."""

class StudyError(ValueError):
    """A study file or study folder that cannot be used."""

@final
class RobotState:
    """A robot's state at one instant, as its controller model sees it: the
    measured joint state and everything the model computes there. Every
    array is a fresh copy. n is the robot's joint count, k its task axes."""

    @property
    def name(self) -> str:
        """Scene name."""
    @property
    def role(self) -> str:
        """``"master"`` or ``"slave"``."""
    @property
    def time(self) -> float:
        """Simulation time of the reading, s."""
    @property
    def observed(self) -> bool:
        """Whether the model's kernels succeeded on this state."""
    @property
    def axes(self) -> List[str]:
        """The task axes, e.g. ``["x", "z"]`` (of ``x, y, z, rx, ry, rz``)."""
    @property
    def q(self) -> _Vector:
        """Joint positions as measured, rad or m, URDF joint order, (n,)."""
    @property
    def qd(self) -> _Vector:
        """Joint velocities as measured or estimated, rad/s or m/s, (n,)."""
    @property
    def q0(self) -> _Vector:
        """Initial joint positions, (n,)."""
    @property
    def x0(self) -> _Vector:
        """Initial task position, m, (k,)."""
    @property
    def x(self) -> _Vector:
        """End-effector task position, m (rad on rotation axes), (k,)."""
    @property
    def xd(self) -> _Vector:
        """End-effector task velocity J qd, (k,)."""
    @property
    def xdd(self) -> Optional[_Vector]:
        """Task acceleration estimated by the sensing stage (an observer),
        else None."""
    @property
    def force(self) -> _Vector:
        """The environment's force on the end effector's pad along the task
        axes, N, as measured, (k,)."""
    @property
    def true_q(self) -> Optional[_Vector]:
        """The plant's true joint positions when the sensors are not exact;
        None when ``q`` is the truth."""
    @property
    def true_qd(self) -> Optional[_Vector]:
        """The plant's true joint velocities, or None."""
    @property
    def M(self) -> _Matrix:
        """The model's joint inertia M(q), (n, n)."""
    @property
    def C(self) -> _Matrix:
        """The model's Christoffel-consistent C(q, qd), (n, n): Mdot - 2C is
        skew-symmetric."""
    @property
    def g(self) -> _Vector:
        """The model's gravity torque g(q), (n,): tau = M qdd + C qd + g."""
    @property
    def J(self) -> _Matrix:
        """The task Jacobian, (k, n): xd = J qd."""
    @property
    def Jdot(self) -> _Matrix:
        """Its time derivative, (k, n)."""
    @property
    def jacobian_6d(self) -> _Matrix:
        """The geometric Jacobian at the end effector, world axes, (6, n):
        linear rows, then angular."""
    @property
    def ee_pose(self) -> _Matrix:
        """The end effector's pose in the world, 4 x 4 homogeneous."""
    @property
    def M_x(self) -> Optional[_Matrix]:
        """Task inertia (J M^-1 J^T)^-1, (k, k). None where J is singular
        (``Simulation.state``; in a controller's input a singular J stops
        the run unless the controller says ``needs_task_dynamics = False``)
        and in the input of a controller that needs none."""
    @property
    def C_x(self) -> Optional[_Matrix]:
        """Task Coriolis matrix, (k, k); None where J is singular."""
    @property
    def G_x(self) -> Optional[_Vector]:
        """Task gravity Jbar^T g, (k,); None where J is singular."""
    @property
    def Jbar(self) -> Optional[_Matrix]:
        """Dynamically consistent inverse M^-1 J^T M_x, (n, k) (J^-1 when
        square): on a redundant arm, (I - J^T Jbar^T) projects a joint torque
        into the null space of the task. None where J is singular."""
    @property
    def condition_number(self) -> Optional[float]:
        """sigma_max / sigma_min of J, or None where the task dynamics failed."""
    @property
    def task_error(self) -> Optional[str]:
        """Why M_x, C_x, G_x and Jbar are None (a singular J), else None."""

@final
class Task:
    """The scene's cooperative task: one master and two or more slaves on
    the same task axes."""

    @property
    def master(self) -> Optional[str]:
        """The master's robot name (None: an external device)."""
    @property
    def slaves(self) -> List[str]:
        """The slaves in scene order: X_S = (X_1 - X_2, X_2 - X_3, ...)."""
    @property
    def task_dim(self) -> int:
        """Task axes per end, m."""
    @property
    def shape_dim(self) -> int:
        """Length of X_S: m per adjacent pair of slaves."""
    @property
    def initial_shape(self) -> _Vector:
        """X_S at t = 0, m."""
    @property
    def workspace_offset(self) -> Optional[_Vector]:
        """The fixed offset from the master's workspace to the slaves' (the
        locked system follows X_m(t - T_f) + offset), or None when the scene
        aligns the workspaces: take X_L(0) - X_m(0) in your ``init``."""
    @property
    def grasp(self) -> Optional[Dict[str, Any]]:
        """The grasped object at rest: ``size_m``, ``grasp_axis``,
        ``grasp_width_m``, ``centre_m``, ``mass_kg``, ``stiffness_n_per_m``;
        None without a sponge."""
    def shape_target(self, t: float) -> Tuple[_Vector, _Vector]:
        """X_S^d(t) and its rate, m and m/s."""
    def slave_share(self, shape: _Torques, k: int) -> _Vector:
        """Slave ``k``'s share of a shape vector (X_S or X_S^d), (m,): the p_k
        with p_k - p_(k+1) = pair k and sum p_k = 0. Slave k tracking the
        locked target plus p_k holds the shape while the slaves' mean
        follows the target."""

@final
class ChannelSamples:
    """What the scene's channel delivers at a control update: each side's
    measured task state as the other side receives it now."""

    @property
    def forward_delay(self) -> float:
        """T_f(t), master to slaves, s."""
    @property
    def backward_delay(self) -> float:
        """T_b(t), slaves to master, s."""
    @property
    def master_x(self) -> _Vector:
        """X_m(t - T_f(t)), m."""
    @property
    def master_xd(self) -> _Vector:
        """Xdot_m(t - T_f(t)), m/s."""
    @property
    def slaves_x(self) -> Dict[str, _Vector]:
        """X_i(t - T_b(t)) of each slave by name, m."""
    @property
    def slaves_xd(self) -> Dict[str, _Vector]:
        """Xdot_i(t - T_b(t)) of each slave by name, m/s."""

@final
class ControlInput:
    """What a Python controller reads at one control update."""

    @property
    def t(self) -> float:
        """Simulation time, s."""
    @property
    def dt(self) -> float:
        """Control period, s (the time to the next update)."""
    @property
    def robots(self) -> Dict[str, RobotState]:
        """Every robot's state by name, in scene order."""
    @property
    def task(self) -> Optional[Task]:
        """The scene's cooperative task, or None."""
    @property
    def channel(self) -> Optional[ChannelSamples]:
        """The channel's delayed samples, or None (no task, or the
        controller says ``reads_channel = False``)."""
    @property
    def x_s_desired(self) -> _Vector:
        """X_S^d(t), the shape set point now (empty without a task), m."""
    @property
    def xd_s_desired(self) -> _Vector:
        """Its rate, m/s."""

@final
class Simulation:
    """A scene's simulation: the robots, the sponge, the channel and the
    scene's controller, at t = 0.

    ``scene_path`` is a scene TOML file (the CLI's). ``set`` overrides its
    values like ``--set``: ``{"sim.duration_s": 2.0, "control.kind": "pd"}``
    (None removes a key). ``rrd`` records the run to that ``.rrd`` file
    (written as ``<rrd>.partial`` and renamed when finished: by ``run()``,
    ``close()``, leaving a ``with`` block, or when the object is freed; a
    controller that keeps a reference to its Simulation keeps it alive, so
    call ``close()``). Steps after ``close()`` are not recorded. Raises
    SceneError for a scene that cannot be used, OSError when the recording
    cannot be created (a folder, a device, an unwritable place).

    The interpreter is released while Rust steps (unless the controller is
    Python code), so simulations on several threads run in parallel. One
    Simulation is used by one thread at a time."""

    def __new__(
        cls,
        scene_path: _StrPath,
        set: Optional[Mapping[str, Any]] = None,
        rrd: Optional[_StrPath] = None,
    ) -> Simulation: ...
    @property
    def robots(self) -> List[str]:
        """The robots' names, scene order."""
    @property
    def roles(self) -> Dict[str, str]:
        """Each robot's role by name."""
    @property
    def dofs(self) -> Dict[str, int]:
        """Each robot's joint count by name."""
    @property
    def dt(self) -> float:
        """The physics step, s."""
    @property
    def control_dt(self) -> float:
        """The control period, s (``control.rate_hz``)."""
    @property
    def total_steps(self) -> int:
        """Physics steps of the whole run."""
    @property
    def settle_s(self) -> float:
        """The summary's errors are measured after this time, s
        (``metrics.settle_s``)."""
    @property
    def scene(self) -> str:
        """The scene file, as given."""
    @property
    def task(self) -> Optional[Task]:
        """The scene's cooperative task, or None."""
    @property
    def time(self) -> float:
        """Simulation time of the next step's start, s (step_count * dt)."""
    @property
    def step_count(self) -> int:
        """Physics steps done."""
    @property
    def finished(self) -> bool:
        """Whether every step of ``sim.duration_s`` is done."""
    @property
    def controller(self) -> str:
        """The controller's name."""
    @property
    def warnings(self) -> List[str]:
        """What the start check found (a robot starting inside the sponge...)."""
    @property
    def rrd(self) -> Optional[Path]:
        """The recording's path once finished, else None."""
    def step(self, n: int = 1) -> None:
        """Advances ``n`` physics steps (fewer at the end of the run). Raises
        the Python controller's own exception if it raised one, else
        SimulationError if the run cannot go on. Ctrl-C raises
        KeyboardInterrupt between steps and the simulation can go on; with a
        Python controller it usually lands inside ``control`` and, like any
        exception there, ends the run."""
    def step_control(self) -> None:
        """The first half of a step: reads the plant and, at a control
        update, runs the channel, the controller and the operator's hand.
        Read or change ``commands``, then call ``step_apply()``."""
    def step_apply(self) -> None:
        """The second half: the commands act on the plant for one step
        (through the actuators, clamped to the URDF's effort limits)."""
    @property
    def commands(self) -> Dict[str, _Vector]:
        """Joint commands by robot name (N m or N, URDF order). Between
        ``step_control()`` and ``step_apply()`` every read gives the same
        dict and arrays, and what you write into them is applied. Assigning
        a dict replaces the commands of the robots it names (held until the
        next update)."""
    @commands.setter
    def commands(self, value: Mapping[str, _Torques]) -> None: ...
    @property
    def applied(self) -> Dict[str, _Vector]:
        """The torques the joints received at the last step, by robot name."""
    def state(self, name: str) -> RobotState:
        """A robot's state: the last reading (taken at the start of the last
        step) and the controller model's M, C, g, J, M_x, C_x, G_x there."""
    def signals(self) -> Optional[Dict[str, Any]]:
        """The loop's signal port at the last control update, or None when
        the controller publishes none. Arrays (m per task axis; the shape
        signals m per adjacent slave pair): ``x_m``, ``x_l``, ``xd_l``,
        ``x_d``, ``e_l``, ``s_l``, ``f_l``, ``x_l_received``,
        ``xd_l_received``, ``e_m``, ``x_s``, ``x_s_desired``, ``e_s``,
        ``s_s``, ``locked_weights``; floats: ``delay_forward_s``,
        ``delay_backward_s``, ``channel_energy_j``."""
    def run(self, progress: bool = False) -> Dict[str, Any]:
        """Runs every remaining step, finishes the recording and returns the
        summary: the keys of ``coteleop run --summary``."""
    def summary(self) -> Dict[str, Any]:
        """The summary of the steps done so far."""
    def set_controller(self, controller: Controller) -> None:
        """Installs a Python controller (see ``Controller``). It is
        initialized on the state now and runs from the next control update;
        an exception in ``init`` is raised here, and the run cannot go on."""
    def close(self) -> None:
        """Finishes the recording; the simulation stays readable."""
    def __enter__(self) -> Simulation: ...
    def __exit__(
        self,
        exc_type: Optional[Type[BaseException]],
        exc: Optional[BaseException],
        tb: Optional[TracebackType],
    ) -> bool: ...

def sweep(
    study_path: _StrPath,
    jobs: Optional[int] = None,
    out: Optional[_StrPath] = None,
    resume: bool = False,
    progress: bool = False,
) -> str: ...
def read_recording_raw(path: _StrPath) -> Dict[str, Any]: ...
