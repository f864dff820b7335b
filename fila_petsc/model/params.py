"""Parameters of the filament model (docs/model.md), validated before any work starts."""
from dataclasses import dataclass, asdict, replace
import math

FRAMES = ("material", "lab")
MODELS = ("rpy-wall", "rpy", "local")   # mobility models (mobility_ref.py documents them)


class ParameterError(ValueError):
    """Bad model input; the message names the parameter (its option is -fil_ and the name) and its allowed range."""


@dataclass(frozen=True)
class FilamentParams:
    """Model parameters in code units (a = eta = K_B = 1 by default; f is dimensionless)."""
    N: int = 20                  # segments
    dL: float = 2.2              # segment length, in a
    a: float = 1.0               # hydrodynamic radius
    eta: float = 1.0             # viscosity
    KB: float = 1.0              # bending stiffness (K_T = KB * twist_ratio)
    twist_ratio: float = 1.0     # K_T / K_B
    f: float = 0.0               # follower force, in K_B / L^2
    kappa0: float = 0.0          # total intrinsic turning angle, rad
    beta: float = 1.0            # stiffness ratio for bending about nu
    frame: str = "material"      # curvature frame: material | lab
    mobility: str = "rpy-wall"   # rpy-wall | rpy | local
    planar: bool = False         # motion restricted to the (x, z) plane
    barrier: float = 100.0       # contact barrier strength, in K_B / a^2

    def __post_init__(self):
        checks = [
            (isinstance(self.N, int) and self.N >= 2, "N", self.N, "an integer >= 2"),
            (self.dL > 0 and math.isfinite(self.dL), "dL", self.dL, "> 0"),
            (self.a > 0 and math.isfinite(self.a), "a", self.a, "> 0"),
            (self.eta > 0 and math.isfinite(self.eta), "eta", self.eta, "> 0"),
            (self.KB > 0 and math.isfinite(self.KB), "KB", self.KB, "> 0"),
            (self.twist_ratio > 0, "twist_ratio", self.twist_ratio, "> 0"),
            (math.isfinite(self.f), "f", self.f, "a finite number"),
            (math.isfinite(self.kappa0) and abs(self.kappa0) < 2 * math.pi,
             "kappa0", self.kappa0, "(-2 pi, 2 pi)"),
            (self.beta > 0 and math.isfinite(self.beta), "beta", self.beta, "> 0"),
            (self.frame in FRAMES, "frame", self.frame, " | ".join(FRAMES)),
            (self.mobility in MODELS, "mobility", self.mobility, " | ".join(MODELS)),
            (self.barrier >= 0, "barrier", self.barrier, ">= 0"),
        ]
        for ok, name, value, allowed in checks:
            if not ok:
                raise ParameterError(f"{name} {value!r} is out of range: allowed {allowed}")
        if self.dL < 2 * self.a:
            raise ParameterError(f"dL {self.dL} must be >= 2 a = {2 * self.a} "
                                 "(segments would overlap their neighbours)")

    @property
    def L(self):
        return self.N * self.dL

    @property
    def KT(self):
        return self.KB * self.twist_ratio

    @property
    def kappa_strain(self):
        """Intrinsic strain kappa0 / ((N - 1) dL): the N centres span (N - 1) dL."""
        return self.kappa0 / ((self.N - 1) * self.dL)

    @property
    def follower_magnitude(self):
        return self.f * self.KB / self.L**2

    @property
    def ndof(self):
        """Dimension of the dynamical state: free orientations of segments 2..N."""
        return (self.N - 1) * (1 if self.planar else 3)

    def with_(self, **kw):
        return replace(self, **kw)

    def as_dict(self):
        return asdict(self)
