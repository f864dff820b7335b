"""scripts/study3_p1_window_plot.py and scripts/study3_p1_window.sh (study 3, the P1 window at
kappa0 = pi/2): the figure from a small synthetic periodic branch, complete or partial, and the window
it reads off the located bifurcation where P1's unstable count leaves 0."""
import importlib.util
import pathlib
import subprocess

import numpy as np

ROOT = pathlib.Path(__file__).resolve().parents[1]


def _plot_module():
    spec = importlib.util.spec_from_file_location("p1_window_plot", ROOT / "scripts" / "study3_p1_window_plot.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def _branch(path, finish=True):
    from fila_petsc.io.branch_file import BranchWriter
    from fila_petsc.model.filament import Filament
    from fila_petsc.model.params import FilamentParams
    from fila_petsc.problems.point import Point
    prm = FilamentParams(f=100.0, kappa0=np.pi / 2)
    q = Filament(prm).upright()
    w = BranchWriter(str(path), {"branch": "periodic", "param": "f"}, prm, "", 1.0, {})
    stable = [1.0 + 0j, 0.6 + 0.3j, 0.6 - 0.3j]
    unstable = [1.0 + 0j, 0.9 + 0.5j, 0.9 - 0.5j]
    for lam, mu, n in ((100.0, stable, 0), (80.0, stable, 0), (74.0, stable, 0), (72.0, unstable, 2)):
        w.add_point(Point(q, 0.15 + (100 - lam) * 3e-3, lam, n_unstable=n, eigenvalues=np.array(mu),
                          spectrum_resolved=True, measures={"mean_bending_energy": lam / 20, "n_trivial": 1}))
        if lam == 74.0:
            w.add_special("torus", Point(q, 0.23, 73.079), 73.079, [0.93 + 0.36j, 0.93 - 0.36j, 1.0 + 0j],
                          np.zeros(prm.ndof, complex), 0, 2, [73.0785, 73.0792])
    if finish:
        w.finish("test")
    else:
        w.close()


def test_window_figure_from_complete_and_partial_branches(tmp_path, capsys):
    mod = _plot_module()
    _branch(tmp_path / "down.h5")
    _branch(tmp_path / "up.h5", finish=False)            # a run stopped by a signal: read as it is
    out = tmp_path / "w.png"
    assert mod.main([str(out), f"{tmp_path / 'down.h5'}=down", f"{tmp_path / 'up.h5.partial'}=up"]) == 0
    assert out.stat().st_size > 10_000
    # the window starts at the located torus (73.079), not at the last stable point (74), and ends at the
    # whirl's torus
    from fila_petsc.io.branch_file import read_branch
    meta, _, pts, special = read_branch(str(tmp_path / "down.h5"))
    lam = np.array([p.lam for p in pts])
    stable = np.array([p.n_unstable == 0 for p in pts])
    assert mod.stable_from(lam, stable, special) == 73.079
    assert mod.stable_from(lam, stable, []) == 74.0 and mod.stable_from(lam, stable & False, []) == np.inf
    assert mod.WHIRL_STABLE == (37.18, 100.439)


def test_window_plot_usage_and_script_syntax():
    mod = _plot_module()
    assert mod.main([]) == 2
    subprocess.run(["bash", "-n", str(ROOT / "scripts" / "study3_p1_window.sh")], check=True)
    opts = (ROOT / "options" / "study3_p1_window_kappa0_pi2.opts").read_text()
    assert "-fil_kappa0 1.5707963267948966" in opts and "-orbit_steps 200" in opts
