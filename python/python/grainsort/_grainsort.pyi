"""Type stubs of grainsort's compiled module (re-exported by the grainsort package)."""

import os
from typing import Any, Dict, List, Optional, Union

import numpy as np
import numpy.typing as npt

from grainsort._pandas import Frames

__version__: str
sundials_version: str

Scene = Union[Dict[str, Any], str, "os.PathLike[str]", None]
"""A dict with the keys of a TOML scene, the path of a TOML scene file, or None (the default scene)."""

class SceneError(ValueError):
    """A scene, its overrides or a sweep was refused: the one-line message names the field and its allowed range."""

class SolverError(RuntimeError):
    """The integrator failed; the attributes say where, and ``run`` keeps what was computed.

    Like every exception grainsort raises, it pickles with its attributes (``multiprocessing`` can return it).
    """

    run: "Run"
    """Everything computed up to the failure: ``run.tau[-1] == tau``."""
    flag: str
    """The readable flag, e.g. ``CV_TOO_MUCH_WORK`` or ``WALL_BUDGET_EXCEEDED``."""
    kind: str
    """``cvode``, ``arkode``, ``step-budget``, ``wall-budget``, ``setup``, ``explicit-rhs`` or ``interrupted``."""
    code: Optional[int]
    """SUNDIALS' numeric flag, None for grainsort's own failures."""
    tau: float
    """The time reached."""
    step: float
    """The step size being attempted."""
    message: str
    """The integrator's own message, where it gave one."""

class EstimateError(RuntimeError):
    """A run completed, but a comparison run of its error estimate failed (``verify=True``, or the first run of a
    scene's ``accuracy``): nothing computed is lost."""

    run: "Run"
    """The completed run, as ``simulate`` without ``verify`` returns it (no ``summary["error_estimate"]``)."""
    rerun: Optional["Run"]
    """The comparison run up to its failure; None when it was refused or not computable."""
    flag: str
    """The comparison run's flag, e.g. ``CV_TOO_MUCH_WORK``; ``NOT_COMPUTABLE`` or ``INVALID_SCENE`` when it did not run."""
    kind: str
    """As ``SolverError.kind``, or ``not-computable`` / ``invalid-scene``."""
    code: Optional[int]
    """SUNDIALS' numeric flag, None for grainsort's own failures."""
    tau: Optional[float]
    """The time the comparison run reached; None when it did not run."""
    step: Optional[float]
    """The step size it was attempting; None when it did not run."""
    message: str
    """The integrator's own message, or the one-line error."""

class AccuracyError(RuntimeError):
    """A scene's ``accuracy`` was not reached: the refinement reached its limits, or a later run of it failed."""

    run: "Run"
    """The last run whose estimate completed, with ``summary["error_estimate"]`` and ``summary["accuracy"]`` (what was tried)."""
    cause: Optional[Union[SolverError, EstimateError]]
    """None when the refinement's limits stopped it; else (also ``__cause__``) the SolverError of the refined run that
    failed, or the EstimateError of the refined run whose estimate failed, each with its runs."""

class Run:
    """The result of :func:`simulate`: profiles at the kept output times, centroids, progress times and the summary.

    ``x``, ``c_a`` and ``c_b`` are ``len(tau) x len(z)``: row k is the profile at ``tau[k]``.
    It pickles with its arrays and dicts, as ``Steady`` and ``Sensitivity`` do.
    """

    @property
    def tau(self) -> npt.NDArray[np.float64]:
        """τ of each kept profile."""
    @property
    def z(self) -> npt.NDArray[np.float64]:
        """Cell centres z = y/h."""
    @property
    def x(self) -> npt.NDArray[np.float64]:
        """X = (n_A − n_B)/(2n), ``len(tau) x len(z)``."""
    @property
    def c_a(self) -> npt.NDArray[np.float64]:
        """Volume concentration of A, as ``x``."""
    @property
    def c_b(self) -> npt.NDArray[np.float64]:
        """Volume concentration of B, as ``x``."""
    @property
    def u(self) -> npt.NDArray[np.float64]:
        """Grain velocity u' in units of √(g r_AB), as ``x``."""
    @property
    def t(self) -> Optional[npt.NDArray[np.float64]]:
        """Time in seconds of each kept profile, τ·√(r_AB/g); None unless the scene gives ``grains``."""
    @property
    def y(self) -> Optional[npt.NDArray[np.float64]]:
        """Cell centres in metres above the bed, z·h; None unless the scene gives ``grains``."""
    @property
    def transport(self) -> Dict[str, npt.NDArray[np.float64]]:
        """1-D arrays ``tau``, ``q_a``, ``q_b``, ``mean_velocity``, ``distance`` (NaN where not integrated) at every output time."""
    @property
    def centroids(self) -> Dict[str, npt.NDArray[np.float64]]:
        """1-D arrays ``tau``, ``z_a``, ``z_b``, ``progress`` (NaN where undefined) at every output time, and ``t`` (s) when the scene gives ``grains``."""
    @property
    def t_progress(self) -> Dict[float, float]:
        """{level: τ}: the first τ at which sorting progress reached each level watched."""
    @property
    def evolution(self) -> str:
        """"time", or "downstream" for a run in distance x' = x/r_AB: then ``tau``, ``t_progress`` and ``t`` are x', L_p and x in m."""
    @property
    def distance(self) -> Optional[npt.NDArray[np.float64]]:
        """Downstream, x' of each kept profile (``tau``); None for a run in time."""
    @property
    def l_progress(self) -> Optional[Dict[float, float]]:
        """Downstream, {level: L_p}: the sorting length of each level reached; None for a run in time."""
    @property
    def distance_m(self) -> Optional[npt.NDArray[np.float64]]:
        """Downstream with ``grains``, the distance in metres of each kept profile; else None."""
    @property
    def stop_reason(self) -> str:
        """``end-time``, ``progress``, ``steady-state``, or ``solver-failure`` for a partial run."""
    @property
    def stats(self) -> Dict[str, Any]:
        """The integrator's counters, as in summary.json."""
    @property
    def summary(self) -> Dict[str, Any]:
        """Everything the command line's summary.json holds."""
    @property
    def warnings(self) -> List[str]:
        """Warnings about the physics or the request."""
    def to_pandas(self) -> Frames:
        """Tidy DataFrames ``profiles`` (tau, z, x, c_a, c_b) and ``centroids``; ImportError without pandas."""

class Steady:
    """The result of :func:`steady`: X∞(z) = ½ tanh(C + (K/2) ln(1 − z)) on the scene's grid."""

    @property
    def z(self) -> npt.NDArray[np.float64]:
        """Cell centres of the scene's grid."""
    @property
    def x(self) -> npt.NDArray[np.float64]:
        """X∞ at ``z``."""
    @property
    def c_a(self) -> npt.NDArray[np.float64]:
        """c_A at ``z``."""
    @property
    def c_b(self) -> npt.NDArray[np.float64]:
        """c_B at ``z``."""
    @property
    def C(self) -> float:
        """The constant C, from the continuous conservation integral."""
    @property
    def interface(self) -> Optional[float]:
        """The interface height z*, or None when it lies outside the domain."""
    @property
    def coefficients(self) -> Dict[str, float]:
        """The coefficients J, G, c, H, K, P."""
    @property
    def centroids(self) -> Dict[str, float]:
        """The centroids z_a, z_b of the steady profile."""
    @property
    def scene(self) -> Dict[str, Any]:
        """The resolved scene."""
    @property
    def warnings(self) -> List[str]:
        """Warnings about the physics."""

Derivative = Dict[str, Optional[float]]
"""``{"derivative": dQ/dθ, "elasticity": ∂ln Q/∂ln θ or None}``."""

class Sensitivity:
    """The result of :func:`sensitivity`: the run and the forward sensitivities of its results.

    Each dict of derivatives maps a parameter to ``{"derivative": …, "elasticity": …}``, as sensitivity.json does;
    the elasticity is None where θ = 0 or the quantity is 0.
    """

    @property
    def run(self) -> Run:
        """The run itself, as :func:`simulate` gives it."""
    @property
    def params(self) -> List[str]:
        """The parameters θ_j (scene keys), in the order of every per-parameter axis."""
    @property
    def values(self) -> npt.NDArray[np.float64]:
        """Their values θ_j."""
    @property
    def tau(self) -> npt.NDArray[np.float64]:
        """The output times of the sensitivities, the stop included."""
    @property
    def z(self) -> npt.NDArray[np.float64]:
        """Cell centres z = y/h."""
    @property
    def dx(self) -> npt.NDArray[np.float64]:
        """∂X/∂θ_j, ``len(params) x len(tau) x len(z)``."""
    @property
    def dz_a(self) -> npt.NDArray[np.float64]:
        """dz_A/dθ_j at each output time, ``len(tau) x len(params)``."""
    @property
    def dz_b(self) -> npt.NDArray[np.float64]:
        """dz_B/dθ_j, as ``dz_a``."""
    @property
    def dprogress(self) -> Optional[npt.NDArray[np.float64]]:
        """dp/dθ_j of sorting progress (total), as ``dz_a``; None when nothing sorts."""
    @property
    def t_progress(self) -> Dict[float, Dict[str, Derivative]]:
        """{level: {param: derivative}} of each progress time t_p the run reached."""
    @property
    def final_centroids(self) -> Dict[str, Dict[str, Derivative]]:
        """``{"z_a": {param: derivative}, "z_b": {…}}``: the centroids at the stop."""
    @property
    def final_separation(self) -> Dict[str, Derivative]:
        """{param: derivative} of z_A − z_B at the stop."""

def simulate(scene: Scene = None, *, overrides: Optional[Dict[str, Any]] = None, verify: bool = False) -> Run:
    """Run a scene in time; ``overrides`` maps dotted keys to values, as ``--set``.

    ``verify=True`` adds ``summary["error_estimate"]`` (spatial and temporal parts, as ``run --verify``); a scene's
    ``accuracy`` refines N and the tolerances to reach it (``summary["accuracy"]``), or raises AccuracyError.
    When a comparison run of the estimate fails, EstimateError carries the completed run (``.run``) and the failure;
    a refinement that fails after an estimate completed raises AccuracyError with that run and the failure as ``cause``.
    """

def steady(scene: Scene = None, *, overrides: Optional[Dict[str, Any]] = None) -> Steady:
    """The closed-form steady state of a scene, without time integration."""

def sweep(
    sweep: Union[Dict[str, Any], str, "os.PathLike[str]"],
    *,
    jobs: Optional[int] = None,
    overrides: Optional[Dict[str, Any]] = None,
    out: Optional[Union[str, "os.PathLike[str]"]] = None,
    retry_failed: bool = False,
) -> List[Dict[str, Any]]:
    """Run every scene of a sweep in parallel; one results.jsonl record (a dict) per scene, in product order.

    With ``out``, into that sweep directory as ``grainsort sweep --out`` does, resuming what is there.

    At most 10⁶ scenes, whose records come back in memory (about 4.4 kB each); ``grainsort sweep`` runs up to 10⁷.

    ``jobs`` is 1 to 4096 threads, or None for one per core (the command line's ``--jobs``). A failed scene's
    ``failure`` is a dict as summary.json's (``kind``, ``flag``, ``code``, ``tau``, ``step``, ``message``).
    """

def fit(
    scene: Scene = None,
    *,
    data: Union[str, "os.PathLike[str]", List[Union[str, "os.PathLike[str]"]]],
    free: Union[str, List[str]],
    overrides: Optional[Dict[str, Any]] = None,
) -> Dict[str, Any]:
    """Fit the ``free`` parameters (a str or a list) to the CSV ``data`` files (a path or a list); a dict shaped as
    fit.json, plus ``scene``."""

def sensitivity(
    scene: Scene = None,
    *,
    params: Union[str, List[str]],
    overrides: Optional[Dict[str, Any]] = None,
) -> Sensitivity:
    """Run a scene with the forward sensitivities (CVODES) of its results with respect to ``params``."""
