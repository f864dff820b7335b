"""The points of branches (problems/point.py) through a branch file: written as a run writes them and read
back, by read_branch and by a resume, they are the points written, field by field."""
import dataclasses

import numpy as np

from fila_petsc.drivers.continuation import BranchRecord
from fila_petsc.io.branch_file import BranchWriter, read_branch
from fila_petsc.model.filament import Filament
from fila_petsc.model.params import FilamentParams
from fila_petsc.problems.point import CurvePoint, Point


def assert_same(a, b):
    """a and b of one type, every field equal (arrays element by element, bit for bit)."""
    assert type(a) is type(b)
    for f in dataclasses.fields(a):
        x, y = getattr(a, f.name), getattr(b, f.name)
        if f.name == "measures":
            assert sorted(x) == sorted(y), f.name
            for k in x:
                np.testing.assert_array_equal(x[k], y[k], err_msg=k)
        elif isinstance(x, np.ndarray) or isinstance(y, np.ndarray):
            np.testing.assert_array_equal(x, y, err_msg=f.name)
        else:
            assert x == y and type(x) is type(y), (f.name, x, y)


def orbit_points(prm):
    """Two points of a periodic branch by multiple shooting (3 stations), with what continuation
    attaches: step, Newton steps, spectrum, trivial multipliers, resolution, measures."""
    fil = Filament(prm)
    rng = np.random.default_rng(5)
    out = []
    for k in range(2):
        stations = np.array([fil.perturb(fil.upright(), 0.1 * rng.standard_normal(fil.ndof)) for _ in range(3)])
        out.append(Point(stations[0], 0.4 + 0.01 * k, 40.0 + k, stations=stations, ds=0.0 if k == 0 else 0.05,
                         newton=2 * k, n_unstable=k, eigenvalues=np.array([1.0 + 0j, 0.9 + 0.3j, 0.9 - 0.3j]),
                         trivial=[0], spectrum_resolved=k == 0,
                         measures={"mean_bending_energy": 1.5 + k, "tip": fil.tip(stations[0]), "n_trivial": 1}))
    return out


def test_points_written_and_read_back_are_the_points_written(tmp_path):
    prm = FilamentParams(f=40.0)
    path = str(tmp_path / "b.h5")
    writer = BranchWriter(path, {"branch": "periodic", "param": "f"}, prm, "", 1.0, {})
    record = BranchRecord(writer)                      # the run's writer: in memory and the file's
    points = orbit_points(prm)
    for point in points:
        record.add_point(point)
    writer.close()
    _, _, stored, _ = read_branch(path + ".partial")
    assert len(stored) == len(record.points) == 2
    for point, in_memory, read in zip(points, record.points, stored):
        assert_same(point, in_memory)
        assert_same(point, read)
    again = BranchWriter(path, {"branch": "periodic", "param": "f"}, prm, "", 1.0, {})      # a resume
    for point, read in zip(points, again.resumed_points):
        assert_same(point, read)
    again.close()
    # a steady point: no period (NaN in the file), no stations, trivial multipliers or resolution recorded
    steady = Point(Filament(prm).upright(), None, 10.0, n_unstable=0, eigenvalues=np.array([-1.0 + 2j]))
    path = str(tmp_path / "s.h5")
    writer = BranchWriter(path, {"branch": "steady", "param": "f"}, prm, "", 1.0, {})
    writer.add_point(steady)
    writer.add_special("hopf", steady, 10.05, steady.eigenvalues, np.zeros(prm.ndof), 0, 2, [10.0, 10.1])
    writer.finish("test")
    _, _, (read,), (special,) = read_branch(path)
    assert_same(steady, read)
    assert special["lam"] == 10.05 and special["lam_state"] == 10.0 and np.isnan(special["T"])


def test_curve_points_written_and_read_back_are_the_points_written(tmp_path):
    """A curve's points (fila continue -cont_codim2) as CurvePoints: a Hopf curve's and a fold curve's
    relocation records, the critical value and vector; the values besides the critical ones are not
    stored (a resumed point's are computed again)."""
    prm = FilamentParams(f=30.0)
    fil = Filament(prm)
    q = fil.upright()
    vector = np.linspace(0.0, 1.0, fil.ndof) * (1 - 0.5j)
    hopf = CurvePoint(q, None, 28.0, ds=0.05, newton=3, n_unstable=0, eigenvalues=np.array([1e-9 + 12j, -2 + 0j]),
                      spectrum_resolved=True, lam2=1.6, critical=complex(1e-9, 12.0), vector=vector, free=1,
                      slope=-0.8, crossing=1e-9, crossing_tolerance=1.25e-9, n_unstable_other=0,
                      others=np.array([-2 + 0j]))
    fold = CurvePoint(q, 0.3, 110.5, stations=np.array([q, q]), n_unstable=1, eigenvalues=np.array([1.01 + 0j]),
                      trivial=[0], spectrum_resolved=True, lam2=1.31, critical=complex(1.01, 0.0),
                      vector=np.linspace(0.0, 1.0, fil.ndof), free=0, fold_fit_error=2e-6, fold_step=0.01,
                      crossing_error_note="a fold", n_unstable_other=0)
    path = str(tmp_path / "c.h5")
    writer = BranchWriter(path, {"branch": "codim2", "param": "f", "param2": "kappa0"}, prm, "", 1.0, {})
    for point in (hopf, fold):
        writer.add_point(point)
    writer.finish("test")
    _, _, stored, _ = read_branch(path)
    for point, read in zip((hopf, fold), stored):
        assert_same(dataclasses.replace(point, others=None), read)
