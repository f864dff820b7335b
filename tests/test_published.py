"""Published values of the paper (docs/published_values.md) (within 1%), steady spectra by SLEPc against the dense path."""
import numpy as np
import pytest

from fila_petsc.model.params import FilamentParams
from fila_petsc.spectra.crossing import locate_crossing, spectrum_at

CASES = [
    (0.0, 1.5, "material", "off-plane", (51, 55), 53.0),
    (3 * np.pi / 4, 1.0, "material", "in-plane", (34, 37), 35.5),
    (3 * np.pi / 4, 1.0, "material", "off-plane", (16, 19), 17.8),
    (3 * np.pi / 4, 1.0, "lab", "off-plane", (35, 38), 36.7),
]


@pytest.mark.parametrize("kappa0, beta, frame, kind, bracket, published", CASES)
def test_published_crossings(kappa0, beta, frame, kind, bracket, published):
    f, _ = locate_crossing(FilamentParams(kappa0=kappa0, beta=beta, frame=frame), *bracket, kind, ftol=1e-3)
    assert f == pytest.approx(published, rel=0.01)


def test_double_hopf_two_pairs_cross_together():
    f, lam = locate_crossing(FilamentParams(), 34, 37, "any", ftol=1e-3)
    _, w, _ = spectrum_at(FilamentParams(f=f))
    assert f == pytest.approx(35.3, rel=0.01)
    assert abs(w[0].real) < 1e-2 and abs(w[2].real - w[0].real) < 1e-6     # two pairs, same real part
    assert abs(abs(w[2].imag) - abs(w[0].imag)) < 1e-6


def test_slepc_matches_dense_path():
    from fila_petsc.problems.steady import SteadyProblem
    from fila_petsc.spectra.steady import steady_spectrum
    from fila_petsc.states.steady import steady_from_rest
    problem = SteadyProblem(FilamentParams(f=36, kappa0=3 * np.pi / 4))
    fil = problem.filament()
    q, _ = steady_from_rest(problem)
    for transform in ("plain", "sinvert"):
        out = steady_spectrum(problem, fil, q, 6, "both", 2e-4, transform, 30.0)
        w, wd = out["eigenvalues"], out["dense_eigenvalues"][:6]
        assert np.max(np.abs(w - wd) / np.abs(wd)) < 1e-8, transform
