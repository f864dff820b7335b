"""The points that problems make and continuation follows: a state with its period and the value of the
continued parameter, and what continuation attaches to it on the way (its step, its spectrum, the
measures stored with it). Problems create them (`point_from`); states/, spectra/ and continuation/ read
them; io/branch_file.py writes and reads them, a group of a branch file each (docs/hdf5_layout.md).

Not compared with ==: their arrays have no single truth value (compare field by field)."""
from dataclasses import dataclass, field

import numpy as np


@dataclass(eq=False)
class Point:
    """A steady state (T None) or periodic orbit at one value of the problem's parameter `param`. The
    fields after lam are continuation's: their defaults where it has attached nothing (a state solved
    alone, a trial of a corrector)."""
    q: np.ndarray                       # the state: segment quaternions (N, 4); an array's (M, N, 4)
    T: float                            # the period, tau; None for a steady state
    lam: float                          # the value of the problem's parameter
    stations: np.ndarray = None         # multiple shooting: the orbit's M stations (M, N, 4), the first q
    ds: float = 0.0                     # the arclength step that reached it (0: a branch's first point)
    newton: int = 0                     # the corrector's Newton steps to it; a curve point's: its trial states
    n_unstable: int = None              # unstable eigenvalues (Re > 0) or non-trivial multipliers (|mu| > 1)
    eigenvalues: np.ndarray = None      # its spectrum: eigenvalues (1/tau) or Floquet multipliers
    trivial: list = None                # indices into its multipliers of the unit ones symmetries give
    spectrum_resolved: bool = None      # whether its spectrum is worth locating bifurcations by (None: unknown)
    measures: dict = field(default_factory=dict)   # stored with it: mean_bending_energy (K_B/L), tip (a), n_trivial


@dataclass(eq=False)
class CurvePoint(Point):
    """A point of a curve of special points followed in two parameters (continuation/codim2.py): the
    state at (lam, lam2) whose critical eigenvalue or multiplier sits on its boundary, and how its
    relocation found it. Fields left None are those its kind of relocation does not give (a fold's
    slope, another curve's fold_step)."""
    lam2: float = None                  # the second parameter's value (always given)
    critical: complex = None            # the critical eigenvalue (1/tau) or multiplier
    vector: np.ndarray = None           # the critical mode's eigenvector; a fold's: its null direction (chart)
    free: int = None                    # the coordinate relocated, the other held: 0 lam, 1 lam2
    slope: float = None                 # dg/dx of the relocation's last secant (g: the crossing function)
    crossing: float = None              # g at the point
    crossing_tolerance: float = None    # |g / slope|: the free coordinate's remaining error
    crossing_error_estimate: float = None   # the free coordinate's time-step error estimate (orbits)
    crossing_error_asymptotic: bool = None  # whether that estimate is Richardson's
    crossing_error_note: str = None     # why there is no estimate
    fold_fit_error: float = None        # a fold: the free parameter's distance from its parabola's vertex
    fold_step: float = None             # a fold: the spacing of its first trials along the null direction
    n_unstable_other: int = None        # unstable values besides the critical ones (a change: a second crossing)
    others: np.ndarray = None           # those values (not stored: a resumed point's are computed again)
    neighbours: tuple = None            # a fold curve's start: the branch's points on either side of its turn


@dataclass(eq=False)
class TorusPoint:
    """An invariant circle of the time-T map (problems/torus.py): its K nodes in the chart about q_ref,
    the chart of a whole branch."""
    q_ref: np.ndarray                   # the chart's reference state (N, 4)
    c: np.ndarray                       # the nodes' chart coordinates (K, n), rad
    T: float                            # the time of the map, tau: the first angle's period
    rho: float                          # the second angle's advance over T, turns
    lam: float                          # the value of the problem's parameter
    ds: float = 0.0                     # the arclength step that reached it (0: a branch's first point)
    newton: int = 0                     # the corrector's Newton steps to it
