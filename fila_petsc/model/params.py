"""Parameters of the filament model (docs/model.md), validated before any work starts."""
from dataclasses import dataclass, asdict, replace
import math

FRAMES = ("material", "lab")
BASES = ("clamped", "spring", "pinned")   # how the filament above segment 1 is held (docs/model.md)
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
    # profiles along the filament, one factor per link (link j joins segments j and j + 1, counted from
    # the base; N - 1 of them; () is 1 on every link): K_B k_j and beta b_j; the twist stiffness K_T k_j
    # too where twist_scaled. The follower force stays in units of the nominal K_B / L^2.
    stiffness_profile: tuple = ()
    beta_profile: tuple = ()
    twist_scaled: bool = True
    # the base: segment 1 stays clamped (the anchoring stub) and the joint above it, link 1, is
    # clamped as the rest of the filament (today's model), held by a torsional spring in series with its
    # own bending (stiffness base_stiffness K_B/L about mu, base_beta times that about nu), or pinned
    base: str = "clamped"
    base_stiffness: float = 1.0
    base_beta: float = 1.0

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
            (self.base in BASES, "base", self.base, " | ".join(BASES)),
            (self.base_stiffness > 0 and math.isfinite(self.base_stiffness), "base_stiffness", self.base_stiffness,
             "> 0"),
            (self.base_beta > 0 and math.isfinite(self.base_beta), "base_beta", self.base_beta, "> 0"),
        ]
        for ok, name, value, allowed in checks:
            if not ok:
                raise ParameterError(f"{name} {value!r} is out of range: allowed {allowed}")
        if self.dL < 2 * self.a:
            raise ParameterError(f"dL {self.dL} must be >= 2 a = {2 * self.a} "
                                 "(segments would overlap their neighbours)")
        for name in ("stiffness_profile", "beta_profile"):         # stored and read back as arrays
            values = getattr(self, name)
            try:
                values = tuple(float(x) for x in values)
            except (TypeError, ValueError):
                raise ParameterError(f"{name} {values!r}: allowed N - 1 positive numbers, or none") from None
            if values and (len(values) != self.N - 1 or not all(x > 0 and math.isfinite(x) for x in values)):
                raise ParameterError(f"{name} of {len(values)} values (min {min(values):g}): allowed N - 1 = "
                                     f"{self.N - 1} positive finite numbers, one per link, or none")
            object.__setattr__(self, name, values)

    @property
    def L(self):
        return self.N * self.dL

    @property
    def KT(self):
        return self.KB * self.twist_ratio

    @property
    def link_stiffness(self):
        """k_j on each of the N - 1 links (the bending stiffness K_B k_j), link 1's the base's: in series
        with a spring of base_stiffness K_B/L (1/k_1 + N/base_stiffness), or 0 where pinned."""
        k = self.stiffness_profile or (1.0,) * (self.N - 1)
        if self.base == "clamped":
            return k
        first = 0.0 if self.base == "pinned" else 1.0 / (1.0 / k[0] + self.N / self.base_stiffness)
        return (first,) + k[1:]

    @property
    def link_twist(self):
        """The twist stiffness's factor on each link: k_j where twist_scaled, else 1."""
        return self.link_stiffness if self.twist_scaled else (1.0,) * (self.N - 1)

    @property
    def link_beta(self):
        """b_j on each link (the anisotropy beta b_j); at a spring base link 1's makes its stiffness about
        nu that of its own, beta b_1 k_1, in series with the spring's, base_beta base_stiffness."""
        b = self.beta_profile or (1.0,) * (self.N - 1)
        if self.base != "spring":
            return b
        k = self.stiffness_profile or (1.0,) * (self.N - 1)
        nu = 1.0 / (1.0 / (self.beta * b[0] * k[0]) + self.N / (self.base_beta * self.base_stiffness))
        return (nu / (self.beta * self.link_stiffness[0]),) + b[1:]

    @property
    def isotropic(self):
        """Bending alike about both axes on every link (beta b_j = 1): the straight filament is then
        symmetric under rotations about the wall normal."""
        return all(self.beta * b == 1 for b in self.link_beta)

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


def base_zone(N, length, stiffness=1.0, beta=1.0, width=0.0):
    """The profiles (k_j, b_j) of a zone at the base: links within `length` of the base (in units of L =
    N dL; link j at j dL from it) have stiffness factor `stiffness` and anisotropy factor `beta`, the
    others 1; with `width` > 0 (units of L) they change smoothly instead, as 1/2 (1 - tanh((s - length) /
    width)) of the way from 1. Uniform profiles (stiffness = beta = 1, or no link in a step zone) are ()."""
    s = [j / N for j in range(1, N)]                 # j dL / (N dL)
    if width > 0:
        w = [0.5 * (1 - math.tanh((x - length) / width)) for x in s]
    else:
        w = [1.0 if x <= length + 1e-12 else 0.0 for x in s]
    k = tuple(1 + (stiffness - 1) * x for x in w)
    b = tuple(1 + (beta - 1) * x for x in w)
    return (() if all(x == 1 for x in k) else k), (() if all(x == 1 for x in b) else b)
