"""XDMF sidecars (fila export xdmf, -xdmf): well-formed XDMF 3, one grid per frame in a Temporal collection,
every HDF5 reference a whole dataset of the companion with the declared dimensions holding the filament;
and, where ParaView is installed, what its default (XDMF 3) reader and its legacy XDMF reader read."""
import json
import os
import shutil
import subprocess
import xml.etree.ElementTree as ET

import h5py
import numpy as np
import pytest

from conftest import run_fila
from fila_petsc.io.branch_file import BranchWriter
from fila_petsc.io.hdf5 import write_points
from fila_petsc.model.geometry import arc, positions, tangents
from fila_petsc.model.params import FilamentParams
from fila_petsc.problems.point import Point


def resolve(xdmf):
    """Every grid of the document as {"time", "N", "centres", "tangent", "mu", "nu", "scalars"}, each
    DataItem checked: inline XML or an HDF reference naming an existing dataset of the companion
    (PATH.xdmf.h5) of the declared dimensions; no HyperSlab, Function or JOIN items (ParaView's XDMF 3
    reader reads no points through a HyperSlab)."""
    root = ET.parse(xdmf).getroot()
    assert root.tag == "Xdmf" and root.get("Version") == "3.0"
    series = root.find("Domain/Grid")
    assert series.get("GridType") == "Collection" and series.get("CollectionType") == "Temporal"
    folder = os.path.dirname(xdmf)
    files = {}

    def dataset(item):
        assert item.get("Format") == "HDF"
        name, path = item.text.strip().split(":", 1)
        assert name == os.path.basename(xdmf) + ".h5", item.text
        if name not in files:
            files[name] = h5py.File(os.path.join(folder, name), "r")
        assert path in files[name], f"{item.text} does not resolve"
        data = files[name][path]
        assert data.shape == tuple(int(d) for d in item.get("Dimensions").split()), item.text
        return data

    def values(item):
        assert item.get("ItemType", "Uniform") == "Uniform" and not item.findall("DataItem"), item.attrib
        if item.get("Format") == "XML":
            return float(item.text)
        return dataset(item)[()]

    grids = []
    try:
        for grid in series.findall("Grid"):
            assert grid.get("GridType") == "Uniform"
            topology = grid.find("Topology")
            assert topology.get("TopologyType") == "Polyline" and topology.get("NumberOfElements") == "1"
            N = int(topology.get("NodesPerElement"))
            assert np.array_equal(values(topology.find("DataItem")), [np.arange(N)])
            g = {"time": float(grid.find("Time").get("Value")), "N": N,
                 "centres": values(grid.find("Geometry/DataItem")), "scalars": {}}
            assert grid.find("Geometry").get("GeometryType") == "XYZ" and g["centres"].shape == (N, 3)
            for attribute in grid.findall("Attribute"):
                v = values(attribute.find("DataItem"))
                if attribute.get("Center") == "Node":
                    assert attribute.get("AttributeType") == "Vector" and v.shape == (N, 3)
                    g[attribute.get("Name")] = v
                else:
                    assert attribute.get("Center") == "Grid" and attribute.get("AttributeType") == "Scalar"
                    g["scalars"][attribute.get("Name")] = v
            grids.append(g)
    finally:
        for fh in files.values():
            fh.close()
    return grids


def test_ivp_with_xdmf_option(tmp_path):
    out = tmp_path / "w.h5"
    run_fila("ivp", "-fil_N", 6, "-fil_f", 40, "-ivp_t_final", 0.03, "-ivp_dt", 0.005, "-ivp_output_dt", 0.01,
             "-o", out, "-xdmf", "-quiet", check=0)
    grids = resolve(str(tmp_path / "w.xdmf"))
    with h5py.File(out, "r") as fh:
        t, q, centres = fh["trajectory/t"][()], fh["trajectory/q"][()], fh["trajectory/centres"][()]
    assert len(grids) == len(t) == 4
    for k, g in enumerate(grids):
        assert g["time"] == t[k] and g["N"] == 6
        assert np.array_equal(g["centres"], centres[k])
        assert np.allclose(g["tangent"], tangents(q[k]), atol=1e-14)
        assert np.allclose(np.einsum("ij,ij->i", g["tangent"], g["mu"]), 0, atol=1e-12)
        assert np.allclose(np.cross(g["tangent"], g["mu"]), g["nu"], atol=1e-12)
    # the sidecar again, into another folder by -o: the references follow it
    other = tmp_path / "elsewhere" / "w_again.xdmf"
    res = run_fila("export", "xdmf", out, "-o", other, check=0)
    assert "4 frames" in res.stdout
    assert [g["time"] for g in resolve(str(other))] == list(t)


def branch_file(path, n=5):
    """A steady branch in f of arcs of growing curvature, as fila continue writes it, with a special point."""
    p = FilamentParams(N=8, kappa0=0.5)
    meta = {"branch": "steady", "param": "f", "start": 0.0, "end": 20.0}
    w = BranchWriter(str(path), meta, p, "-cont_end 20", 1.0, {"code": "test"})
    for k in range(n):
        q = arc(p, 0.5 + 0.1 * k)
        w.add_point(Point(q, None, 5.0 * k, n_unstable=k // 3, eigenvalues=np.array([-1.0 + 0.5j]),
                          measures={"mean_bending_energy": 0.1 * k}))
    w.add_special("hopf", Point(arc(p, 0.7), None, 12.5), 12.5, np.array([0.01 + 2j]), np.zeros(21, complex), 0, 2,
                  [12.0, 13.0])
    w.finish("end reached")
    return p


def test_branch_export(tmp_path):
    path = tmp_path / "b.h5"
    p = branch_file(path)
    res = run_fila("export", "xdmf", path, check=0)
    assert "5 frames" in res.stdout
    grids = resolve(str(tmp_path / "b.xdmf"))
    assert [g["time"] for g in grids] == [0.0, 5.0, 10.0, 15.0, 20.0]
    for k, g in enumerate(grids):
        q = arc(p, 0.5 + 0.1 * k)
        assert np.allclose(g["centres"], positions(p, q), atol=1e-13)
        assert np.allclose(g["tangent"], tangents(q), atol=1e-14)
        assert g["scalars"]["point"] == k and g["scalars"]["f"] == 5.0 * k
        assert g["scalars"]["n_unstable"] == k // 3 and "T" not in g["scalars"]
    with h5py.File(path, "r") as fh:                 # the result file is left as it was
        assert fh.attrs["complete"] and json.loads(fh.attrs["meta"])["param"] == "f"


@pytest.mark.parametrize("args, message", [
    (["vtk", "X.h5"], "unknown format 'vtk': allowed xdmf"),
    (["xdmf"], "no input file"),
    (["xdmf", "missing.h5"], "missing.h5: no such file (expected a fila trajectory or branch file)"),
    (["xdmf", "points.h5"], "has format 'fila_petsc/points/1' (expected a trajectory file"),
    (["xdmf", "b.h5", "points.h5", "-o", "x.xdmf"], "-o x.xdmf with 2 input files"),
    (["xdmf", "b.h5", "-t"], "unknown option -t: allowed -o OUT.xdmf"),
    (["xdmf", "b.h5", "-o"], "-o needs a file path"),
    (["xdmf", "b.h5", "-o", "x.vtk"], "-o x.vtk: expected a file name ending in .xdmf"),
])
def test_bad_input(tmp_path, args, message):
    branch_file(tmp_path / "b.h5")
    p = FilamentParams(N=8)
    write_points(str(tmp_path / "points.h5"), "steady", 1.0, "", [{"params": p, "attrs": {}, "data": {"q": arc(p)}}],
                 {})
    res = run_fila("export", *[str(tmp_path / a) if a.endswith(".h5") else a for a in args])
    assert res.returncode == 2 and message in res.stderr and len(res.stderr.strip().splitlines()) == 1, res.stderr
    assert not any(f.endswith(".xdmf") for f in os.listdir(tmp_path))


def test_xdmf_needs_o():
    res = run_fila("ivp", "-xdmf", "-ivp_t_final", 0.01)
    assert res.returncode == 2 and "-xdmf needs -o PATH" in res.stderr


# ParaView, run as its own process (pvbatch needs no display to read files; a reader that crashes then fails
# the test instead of taking pytest down). Not installed by scripts/bootstrap.sh: apt-get install paraview.
PVBATCH = shutil.which("pvbatch") or shutil.which("pvpython")
PARAVIEW_SCRIPT = """
import json, sys
from paraview import servermanager
from paraview.simple import OpenDataFile, XDMFReader
path, out = sys.argv[1:3]
result = {}
for kind in ("default", "legacy"):
    reader = OpenDataFile(path) if kind == "default" else XDMFReader(FileNames=[path])
    reader.UpdatePipelineInformation()
    steps = []
    for t in reader.TimestepValues:
        reader.UpdatePipeline(t)
        data = servermanager.Fetch(reader)
        tangent = data.GetPointData().GetArray("tangent")
        fields = data.GetFieldData()
        steps.append({"time": t, "class": data.GetClassName(), "points": data.GetNumberOfPoints(),
                      "cells": data.GetNumberOfCells(),
                      "cell_points": [data.GetCell(c).GetNumberOfPoints() for c in range(data.GetNumberOfCells())],
                      "xyz": [data.GetPoint(i) for i in range(data.GetNumberOfPoints())],
                      "tangent": tangent and [tangent.GetTuple3(i) for i in range(tangent.GetNumberOfTuples())],
                      "fields": sorted(fields.GetArrayName(i) for i in range(fields.GetNumberOfArrays()))})
    result[kind] = {"reader": reader.GetXMLName(), "steps": steps}
with open(out, "w") as fh:
    json.dump(result, fh)
"""


def paraview_read(tmp_path, xdmf):
    """{"default", "legacy"}: {"reader" (its proxy name), "steps" [{"time", "points", "cells", "xyz", ...}]},
    what ParaView's reader for .xdmf files (OpenDataFile's choice) and its legacy XDMF 2 reader read."""
    script, out = tmp_path / "read_xdmf.py", tmp_path / "read_xdmf.json"
    script.write_text(PARAVIEW_SCRIPT)
    # an absolute path: ParaView 5.11's XDMF 3 reader joins a bare file name ("b.xdmf") and the relative
    # HDF5 reference without a separator
    res = subprocess.run([PVBATCH, str(script), os.path.abspath(xdmf), str(out)], capture_output=True, text=True,
                         timeout=300, env=dict(os.environ, OMPI_ALLOW_RUN_AS_ROOT="1",
                                               OMPI_ALLOW_RUN_AS_ROOT_CONFIRM="1"))
    assert res.returncode == 0 and out.exists(), f"{PVBATCH} exited with {res.returncode}:\n{res.stderr[-3000:]}"
    return json.loads(out.read_text())


def check_paraview(read, times, centres, tangent, fields, atol=0.0):
    """Both readers: one step per frame at its time, each the N centres (to `atol`) in one poly-line cell."""
    assert read["default"]["reader"].startswith("Xdmf3Reader"), read["default"]["reader"]
    assert read["legacy"]["reader"] == "XdmfReader"
    n, N = centres.shape[:2]
    for kind in ("default", "legacy"):
        steps = read[kind]["steps"]
        assert np.allclose([s["time"] for s in steps], times, rtol=1e-15, atol=0), kind
        for k, s in enumerate(steps):
            assert (s["points"], s["cells"], s["cell_points"]) == (N, 1, [N]), (kind, k, s["points"], s["cells"])
            assert np.allclose(s["xyz"], centres[k], rtol=0, atol=atol), (kind, k)
            assert s["tangent"] and np.allclose(s["tangent"], tangent[k], atol=1e-14), (kind, k)
            assert set(fields) <= set(s["fields"]), (kind, k, s["fields"])


@pytest.mark.skipif(PVBATCH is None, reason="no pvbatch/pvpython on this machine (apt-get install paraview): "
                                            "the sidecars were not opened in ParaView")
def test_paraview_opens_trajectory(tmp_path):
    out = tmp_path / "w.h5"
    run_fila("ivp", "-fil_N", 6, "-fil_f", 40, "-ivp_t_final", 0.03, "-ivp_dt", 0.005, "-ivp_output_dt", 0.01,
             "-o", out, "-xdmf", "-quiet", check=0)
    with h5py.File(out, "r") as fh:
        t, q, centres = fh["trajectory/t"][()], fh["trajectory/q"][()], fh["trajectory/centres"][()]
    assert len(t) == 4 and not np.allclose(centres[-1], centres[0])
    check_paraview(paraview_read(tmp_path, tmp_path / "w.xdmf"), t, centres, [tangents(qk) for qk in q],
                   ["curvature_energy", "step"])


@pytest.mark.skipif(PVBATCH is None, reason="no pvbatch/pvpython on this machine (apt-get install paraview): "
                                            "the sidecars were not opened in ParaView")
def test_paraview_opens_branch(tmp_path):
    path = tmp_path / "b.h5"
    p = branch_file(path)
    run_fila("export", "xdmf", path, check=0)
    with h5py.File(path, "r") as fh:
        q = np.array([fh["points"][k]["q"][()].reshape(p.N, 4) for k in sorted(fh["points"])])
    centres = np.array([positions(p, qk) for qk in q])
    read = paraview_read(tmp_path, tmp_path / "b.xdmf")
    check_paraview(read, [0.0, 5.0, 10.0, 15.0, 20.0], centres, [tangents(qk) for qk in q],
                   ["point", "f", "n_unstable", "mean_bending_energy"], atol=1e-13)
