"""The Python API (fila_petsc.ivp, steady, orbit, continue_branch, torus, track_edge, open, load, run): the
tutorial of docs/python.md runs as written, the orbit, branch and edge calls are the commands', every kind
of result file opens and loads, and bad input raises FilaError with the command line's message."""
import dataclasses
import json
import os
import re
import subprocess
import sys

import numpy as np
import pytest

from conftest import ROOT
from fila_petsc.io.sweep_file import COLUMNS, write_map


@pytest.mark.slow
def test_the_documented_example_runs(tmp_path):
    text = open(os.path.join(ROOT, "docs", "python.md")).read()
    blocks = re.findall(r"```python\n(.*?)```", text, re.S)
    assert blocks, "docs/python.md has no python block"
    script = tmp_path / "example.py"
    script.write_text("\n".join(blocks))
    res = subprocess.run([sys.executable, str(script)], cwd=tmp_path, capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stdout + res.stderr
    assert "2 fila steady: -fil_N 1 is out of range: allowed >= 2" in res.stdout
    assert re.search(r"hopf at f = 35\.\d+: 0 -> \d unstable", res.stdout), res.stdout


def test_open_a_phase_map_and_refuse_a_foreign_file(tmp_path):
    import fila_petsc
    rows = [{**{k: 1.0 for k in COLUMNS}, "f": f, "label": "whirling", "point_file": f"p{k:05d}.h5"}
            for k, f in enumerate((40.0, 45.0))]
    write_map(str(tmp_path / "map.h5"), rows, ["f"], "", {}, True)
    m = fila_petsc.open(tmp_path / "map.h5")
    assert m.kind == "phase_map" and m.command == "sweep" and m.states is None
    assert list(m.measures["label"]) == ["whirling"] * 2 and np.array_equal(m.measures["f"], [40, 45])
    import h5py
    with h5py.File(tmp_path / "other.h5", "w") as fh:
        fh.attrs["format"] = "somebody/else"
    with pytest.raises(ValueError, match="not a fila result file"):
        fila_petsc.open(tmp_path / "other.h5")


def test_bad_command_and_option_list(tmp_path):
    # in a subprocess: MPI initialised in the test process would leak its environment into later mpiexec runs
    script = tmp_path / "bad.py"
    script.write_text("""
import fila_petsc
for command, options in [("plot", {}), ("steady", ["40"]), ("steady", {"fil_ff": 3})]:
    try:
        fila_petsc.run(command, options)
    except fila_petsc.FilaError as err:
        print(err.status, err)
""")
    res = subprocess.run([sys.executable, str(script)], cwd=tmp_path, capture_output=True, text=True, timeout=120)
    assert res.returncode == 0, res.stderr
    assert res.stdout.splitlines() == [
        "2 fila: 'plot' is not a solver command: allowed ivp | steady | orbit | continue | spectrum | sweep | torus "
        "| bisect",
        "2 fila steady: '40' is not an option name (expected -name [value])",
        "2 fila steady: unknown option(s): -fil_ff (did you mean -fil_f?); run with -help for the list; solver "
        "options go under -steady_snes_, -steady_ksp_, -steady_pc_, -eps_, -st_, -bv_, -ds_, -rg_"]


@pytest.mark.slow
def test_the_orbit_call_is_the_command_bit_for_bit_and_shares_ranks(tmp_path):
    """fila_petsc.orbit is what `fila orbit` runs: from one IVP file the same period and multipliers to
    the last bit; under mpiexec -n 2 with comm=COMM_WORLD both ranks hold the orbit of multiple shooting
    over 2 segments, and it is the serial one's (the segments' integrations split, bit for bit)."""
    from conftest import run_fila
    ivp = tmp_path / "ivp.h5"
    run_fila("ivp", "-fil_N", 10, "-fil_f", 40, "-ivp_t_final", 6, "-ivp_dt", 0.002, "-o", ivp, "-quiet", check=0)
    run_fila("orbit", "-fil_N", 10, "-fil_f", 40, "-orbit_init_file", ivp, "-orbit_steps", 100, "-orbit_segments", 2,
             "-summary", tmp_path / "cli.json", "-quiet", check=0)
    script = tmp_path / "ranks.py"
    script.write_text(f"""
import json
from mpi4py import MPI
import fila_petsc
o = fila_petsc.orbit({{"N": 10, "f": 40}}, {str(ivp)!r}, steps=100, segments=2, comm=MPI.COMM_WORLD)
rows = MPI.COMM_WORLD.gather([MPI.COMM_WORLD.Get_rank(), o.T, o.summary["floquet_multipliers"]])
if rows:
    print(json.dumps(rows))
""")
    env = dict(os.environ, OMPI_ALLOW_RUN_AS_ROOT="1", OMPI_ALLOW_RUN_AS_ROOT_CONFIRM="1")
    res = subprocess.run(["mpiexec", "--oversubscribe", "-n", "2", sys.executable, str(script)], cwd=tmp_path,
                         capture_output=True, text=True, timeout=300, env=env)
    assert res.returncode == 0, res.stdout + res.stderr
    rows = json.loads(res.stdout.splitlines()[-1])
    cli = json.loads((tmp_path / "cli.json").read_text())
    assert [r[0] for r in rows] == [0, 1]
    for _, T, mu in rows:
        assert T == cli["period"] and mu == cli["floquet_multipliers"]


@pytest.mark.slow
def test_a_branch_in_memory_saves_the_file_the_command_writes(tmp_path):
    """fila_petsc.continue_branch is `fila continue`: the upright branch with its Hopf point and the
    whirling branch born there, saved, store every point and special point of the command's files to
    the last bit."""
    from conftest import run_fila
    steady, whirl = tmp_path / "steady.h5", tmp_path / "whirl.h5"
    run_fila("continue", "-fil_N", 10, "-fil_f", 30, "-cont_end", 40, "-o", steady, "-quiet", check=0)
    run_fila("continue", "-fil_N", 10, "-fil_f", 35.3, "-cont_branch", "periodic", "-cont_init_file", steady,
             "-cont_special", 0, "-cont_hopf_mode", "rotating", "-cont_end", 40, "-cont_max_points", 3,
             "-orbit_steps", 100, "-o", whirl, "-quiet", check=0)
    script = tmp_path / "branch.py"
    script.write_text("""
import fila_petsc
upright = fila_petsc.continue_branch({"N": 10, "f": 30}, end=40)
upright.save("api_steady.h5")
fila_petsc.continue_branch({"N": 10, "f": 35.3}, end=40, start=upright, special=0, kind="periodic", rotating=True,
                           max_points=3, orbit_steps=100).save("api_whirl.h5")
# the command's steady branch read back: the same whirl from its Hopf point
fila_petsc.continue_branch({"N": 10, "f": 35.3}, end=40, start=fila_petsc.load("steady.h5"), special=0,
                           kind="periodic", rotating=True, max_points=3, orbit_steps=100).save("load_whirl.h5")
""")
    res = subprocess.run([sys.executable, str(script)], cwd=tmp_path, capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stdout + res.stderr
    import h5py
    for name, ours in (("steady", "api_steady"), ("whirl", "api_whirl"), ("whirl", "load_whirl")):
        with h5py.File(tmp_path / f"{name}.h5") as cli, h5py.File(tmp_path / f"{ours}.h5") as api:
            meta = [{k: x for k, x in json.loads(f.attrs["meta"]).items() if k != "init_file"} for f in (cli, api)]
            assert meta[0] == meta[1] and cli.attrs["end_reason"] == api.attrs["end_reason"]
            assert len(cli["points"]) > 2 and len(cli["special"]) == (1 if name == "steady" else 0)
            for group in ("points", "special"):
                assert sorted(cli[group]) == sorted(api[group])
                for k in cli[group]:
                    a, b = cli[group][k], api[group][k]
                    assert sorted(a) == sorted(b) and all(np.array_equal(a[d][()], b[d][()]) for d in a)
                    assert {n: str(v) for n, v in a.attrs.items()} == {n: str(v) for n, v in b.attrs.items()}


@pytest.mark.slow
def test_the_edge_call_is_the_command(tmp_path):
    """fila_petsc.track_edge is what `fila bisect` runs: between in-plane beating (N = 10, f = 60) and a
    state off its plane, the same edge frames as the command's file and the same summary, its edge orbit
    (the beating, unstable off the plane) included, to the last bit (wall times and PETSc's version aside:
    Python loads it only for the orbit)."""
    from conftest import run_fila
    from fila_petsc.attractors.edge import EdgeSettings, EdgeTracker
    from fila_petsc.model.filament import Filament
    from fila_petsc.model.params import FilamentParams
    from fila_petsc.model.tau import relaxation_time
    p = FilamentParams(N=10, f=60.0)
    fil = Filament(p)
    w = np.zeros(fil.ndof)
    w[1::3] = 0.05                                          # in the (x, z) plane
    beating, _ = EdgeTracker(fil, relaxation_time(p), EdgeSettings()).integrate(fil.perturb(fil.upright(), w), 8.0)
    w = np.zeros(fil.ndof)
    w[0::3] = 0.05                                          # off it
    np.save(tmp_path / "a.npy", beating)
    np.save(tmp_path / "b.npy", fil.perturb(beating, w))
    settings = {"horizon": 1.5, "window": 0.7, "delta": 1e-2, "segment": 0.4, "time": 0.4}
    run_fila("bisect", "-fil_N", 10, "-fil_f", 60, "-bisect_a", tmp_path / "a.npy", "-bisect_b", tmp_path / "b.npy",
             *[x for k, v in settings.items() for x in (f"-bisect_{k}", v)], "-o", tmp_path / "edge.h5",
             "-summary", tmp_path / "cli.json", "-quiet", check=0)
    settings["total"] = settings.pop("time")
    script = tmp_path / "edge.py"
    script.write_text(f"""
import json
import numpy as np
import fila_petsc
track = fila_petsc.track_edge({{"N": 10, "f": 60}}, "a.npy", np.load("b.npy"), **{settings!r})
np.savez("frames.npz", t=track.t, tip=track.tip, q=track.q, centres=track.centres)
json.dump(track.summary, open("api.json", "w"))
print(track.orbit.T)
""")
    res = subprocess.run([sys.executable, str(script)], cwd=tmp_path, capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stdout + res.stderr

    def timeless(x):
        if isinstance(x, dict):
            return {k: timeless(v) for k, v in x.items() if not k.endswith("wall_s")}
        return [timeless(v) for v in x] if isinstance(x, list) else x
    cli, api = (json.loads((tmp_path / name).read_text()) for name in ("cli.json", "api.json"))
    assert cli["edge_orbit"]["period"] == float(res.stdout.split()[-1])
    # the versions of the libraries loaded: the command loads PETSc at its start, Python for the orbit
    assert {k: v for k, v in api.pop("versions").items() if k not in ("petsc", "slepc")} == {
        k: v for k, v in cli.pop("versions").items() if k not in ("petsc", "slepc")}
    assert timeless(api) == timeless(cli)
    import h5py
    frames = np.load(tmp_path / "frames.npz")
    with h5py.File(tmp_path / "edge.h5") as fh:
        assert len(frames["t"]) > 100
        for name in ("t", "tip", "q", "centres"):
            assert np.array_equal(frames[name], fh["trajectory"][name][()])


def test_the_python_defaults_are_the_commands():
    """Each settings dataclass, left at its defaults, is what its command builds from the defaults of its
    options: a Python call and the command line without options solve the same problem."""
    from fila_petsc.cli.groups import (CONT_OPTIONS, IVP_OPTIONS, ORBIT_OPTIONS, branch_spec, ivp_settings,
                                       orbit_settings)
    from fila_petsc.attractors.classify import CRITERIA
    from fila_petsc.cli.steady_points import SPECTRUM_OPTIONS, STEADY_OPTIONS, spectrum_settings, steady_settings
    from fila_petsc.cli.sweep import OPTIONS as SWEEP_OPTIONS, settings as sweep_settings
    from fila_petsc.drivers.sweep import SettleSettings
    from fila_petsc.drivers.continuation import BranchSpec
    from fila_petsc.drivers.ivp import IVPSettings
    from fila_petsc.drivers.orbit import OrbitSettings
    from fila_petsc.drivers.steady import SpectrumSettings, SteadySettings

    def defaults(options):
        return {o.name: o.default for o in options}
    assert orbit_settings(defaults(ORBIT_OPTIONS)) == OrbitSettings()
    assert ivp_settings(defaults(IVP_OPTIONS)) == IVPSettings()
    assert branch_spec(defaults(CONT_OPTIONS)) == BranchSpec()
    assert steady_settings(defaults(STEADY_OPTIONS)) == SteadySettings()
    assert spectrum_settings(defaults(SPECTRUM_OPTIONS)) == SpectrumSettings()
    swept = sweep_settings(defaults(SWEEP_OPTIONS))          # the classifier's thresholds: its own defaults
    assert swept.criteria == CRITERIA and dataclasses.replace(swept, criteria=None) == SettleSettings()
    from fila_petsc.cli.torus import TORUS_OPTIONS, torus_settings
    from fila_petsc.drivers.torus import TorusSettings
    circles = torus_settings(defaults(TORUS_OPTIONS))       # the end unset: NaN, which equals nothing
    assert circles.end != circles.end and dataclasses.replace(circles, end=0.0) == TorusSettings(end=0.0)
    from fila_petsc.cli.bisect import BISECT_OPTIONS, edge_settings
    from fila_petsc.drivers.edge import EdgeSettings
    assert edge_settings(defaults(BISECT_OPTIONS)) == EdgeSettings()


@pytest.mark.slow
def test_load_gives_back_the_calls_types(tmp_path):
    """fila_petsc.load reads what a command wrote as the type the Python call returns, equal to it: the
    IVP's frames, a spectrum file's states with their eigenvalues and eigenvectors, and a branch (its
    points and special points) bit for bit; a phase map has no such type and is refused."""
    from conftest import run_fila
    import fila_petsc
    ivp, spectrum, steady = tmp_path / "ivp.h5", tmp_path / "spectrum.h5", tmp_path / "steady.h5"
    run_fila("ivp", "-fil_N", 10, "-fil_f", 40, "-ivp_t_final", 0.2, "-o", ivp, "-quiet", check=0)
    run_fila("spectrum", "-fil_N", 10, "-fil_f", 20, "-o", spectrum, "-quiet", check=0)
    run_fila("continue", "-fil_N", 10, "-fil_f", 30, "-cont_end", 33, "-o", steady, "-quiet", check=0)
    stored, computed = fila_petsc.load(ivp), fila_petsc.ivp({"N": 10, "f": 40}, t_final=0.2)
    assert isinstance(stored, fila_petsc.api.Trajectory) and not stored.stopped
    assert all(np.array_equal(getattr(stored, k), getattr(computed, k)) for k in ("t", "q", "tip", "centres"))
    [state] = fila_petsc.load(spectrum)
    again = fila_petsc.steady({"N": 10, "f": 20}, spectrum=True)
    assert np.array_equal(state.q, again.q) and np.array_equal(state.eigenvalues, again.eigenvalues)
    assert np.array_equal(state.eigenvectors, again.eigenvectors)
    branch, fresh = fila_petsc.load(steady), fila_petsc.continue_branch({"N": 10, "f": 30}, end=33)
    assert branch.kind == "steady" and branch.end_reason == fresh.end_reason and np.array_equal(branch.lam, fresh.lam)
    assert all(np.array_equal(a.q, b.q) and np.array_equal(a.eigenvalues, b.eigenvalues)
               for a, b in zip(branch.points, fresh.points))
    with pytest.raises(ValueError, match="a branch resumed from a file is that file"):
        branch.save(str(tmp_path / "copy.h5"))
    rows = [{**{k: 1.0 for k in COLUMNS}, "f": 40.0, "label": "whirling", "point_file": "p00000.h5"}]
    write_map(str(tmp_path / "map.h5"), rows, ["f"], "", {}, True)
    with pytest.raises(ValueError, match="no result type for this file"):
        fila_petsc.load(tmp_path / "map.h5")
