"""A steady state and, if asked, its rightmost eigenvalues, in one call: the point of `fila steady` and
`fila spectrum`.

    result = steady_state(FilamentParams(kappa0=2.356, f=17.8), spectrum=SpectrumSettings(nev=4))
    result.q, result.residual, result.eigenvalues"""
import json
from dataclasses import dataclass, field

import numpy as np

from ..io.hdf5 import plain, read_array_layout, read_attrs, read_points
from ..model.array import ArrayLayout
from ..model.params import FilamentParams
from ..problems.steady import SteadyProblem
from ..solvers.accuracy import Accuracy
from ..spectra.steady import METHODS, TRANSFORMS, steady_spectrum
from ..states.steady import solve_steady, steady_from_rest
from . import check_choices

STEADY_INITS = ("rest", "upright", "arc", "file")


@dataclass(frozen=True)
class SteadySettings:
    """init: the start: natural continuation in f from the rest arc ("rest"), the upright state or the
    rest arc itself, or ("file") the guess given; accuracy: the target |F|_inf (rad/tau) every tolerance follows."""
    init: str = "rest"
    accuracy: float = 1e-10

    def __post_init__(self):
        check_choices(self, init=STEADY_INITS)


@dataclass(frozen=True)
class SpectrumSettings:
    """method: slepc | dense | both; transform: plain | sinvert (shift-and-invert about target, 1/tau);
    fd_step: the central differences' step (rad); nev: eigenvalues."""
    method: str = "slepc"
    transform: str = "plain"
    fd_step: float = 2e-4
    nev: int = 6
    target: float = 10.0

    def __post_init__(self):
        check_choices(self, method=METHODS, transform=TRANSFORMS)


@dataclass
class SteadyResult:
    """A converged steady state q ((N, 4) quaternions; an array's (M, N, 4), its `layout` given) of model
    `params`: residual |tau Omega|_inf (rad/tau), the SNES record `info`, tau (code time units), and with
    a spectrum its eigenvalues (1/tau, decreasing real part), eigenvectors (columns) and the solver's
    record `spectrum`."""
    params: object
    q: np.ndarray
    residual: float
    tau: float
    info: dict = field(repr=False)
    spectrum: dict = field(default=None, repr=False)
    layout: object = None

    @property
    def eigenvalues(self):
        return None if self.spectrum is None else self.spectrum["eigenvalues"]

    @property
    def eigenvectors(self):
        return None if self.spectrum is None else self.spectrum["eigenvectors"]

    @classmethod
    def load_all(cls, path):
        """The steady states of a points file (fila steady, fila spectrum), one per point, None where a
        point did not converge; `info` is the point's stored summary, and a spectrum file's points carry
        their eigenvalues and eigenvectors (columns)."""
        attrs, points = read_points(path)
        if attrs.get("command") not in ("steady", "spectrum"):
            raise ValueError(f"{path}: not a steady points file (written by fila {attrs.get('command')})")
        tau = float(read_attrs(path)["tau"])
        array = read_array_layout(path)
        layout = None if array is None else ArrayLayout(*array)
        results = []
        for point in points:
            info, data = json.loads(point["attrs"]["summary"]), point["data"]
            if not point["attrs"]["converged"]:
                results.append(None)
                continue
            spectrum = None
            if "eigenvalues" in data:
                spectrum = {"eigenvalues": data["eigenvalues"] @ np.array([1, 1j]),
                            "eigenvectors": data["eigenvectors"].T if "eigenvectors" in data else None}
            results.append(cls(params=FilamentParams(**{k: plain(v) for k, v in point["params"].items()}),
                               q=data["q"], residual=float(point["attrs"]["residual"]), tau=tau, info=info,
                               spectrum=spectrum, layout=layout))
        return results


def steady_state(params, settings=SteadySettings(), guess=None, spectrum=None, column_comm=None, layout=None):
    """The steady state of model `params` from `guess` ((N, 4) quaternions) or, without one, from the
    start `settings.init` names; with `spectrum` (SpectrumSettings) its rightmost eigenvalues, the dense
    path's columns spread over `column_comm`. With a `layout` (model/array.py), the steady state of the
    array and its spectrum (q (M, N, 4); eigenvectors over every filament's increments). Raises
    SolveFailure (EigenFailure for the spectrum)."""
    problem = SteadyProblem(params, accuracy=Accuracy(settings.accuracy), layout=layout)
    fil = problem.filament()
    if settings.init == "file" and guess is None:
        raise ValueError("SteadySettings.init = 'file' needs a guess")
    if guess is not None:
        q, info = solve_steady(problem, guess)
    elif settings.init == "rest":
        q, info = steady_from_rest(problem)
    else:
        q, info = solve_steady(problem, fil.upright() if settings.init == "upright" else fil.arc())
    record = None
    if spectrum is not None:
        record = steady_spectrum(problem, fil, q, spectrum.nev, spectrum.method, spectrum.fd_step, spectrum.transform,
                                 spectrum.target, column_comm)
    return SteadyResult(params=params, q=q, residual=info["residual"], tau=problem.tau, info=info, spectrum=record,
                        layout=problem.layout)
