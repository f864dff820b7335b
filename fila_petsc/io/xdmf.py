"""XDMF 3 sidecars: a fila trajectory or branch file opened in ParaView or VisIt.

Each frame (a trajectory's stored frame, a branch's stored point) is one Uniform grid: a Polyline through
the N segment centres, with the material frame (t, mu, nu) = R(q) (e_x, e_y, e_z) of each segment as
node vectors (t the tangent) and the frame's scalar measures as grid attributes. An array's frame has
one Polyline per filament (M elements of N nodes, in the lab: each filament's frames turned by its
angle), its curvature energies and filament numbers as element attributes. The grids form a
Temporal collection: time in tau for a trajectory, the continuation parameter for a branch (ParaView
orders frames by time, so a branch that folds back shows its points by parameter value; `point` says
which is which).

Every DataItem is a plain HDF reference to a whole dataset (or inline XML): no HyperSlab, Function or
JOIN items, which ParaView's default XDMF 3 reader does not resolve (it then reads no points). So each
frame's arrays are their own small datasets, written to a companion file next to the XDMF
(PATH.xdmf -> PATH.xdmf.h5): /centres/K, /tangent/K, /mu/K, /nu/K for frame K. For a trajectory the
centres are a copy of /trajectory/centres (the result file is not referenced and not changed). The
companion is named relative to the XDMF's folder, so the two files move together. Layout:
docs/hdf5_layout.md.
"""
import json
import os
import xml.etree.ElementTree as ET

import h5py
import numpy as np

from .hdf5 import FORMAT as TRAJECTORY, plain
from .branch_file import FORMAT as BRANCH
from .storage import failure, remove_if_present, temporary_name, write_whole
from ..model.array import SPACING, ArrayLayout, FilamentArray, turn
from ..model.geometry import positions
from ..model.params import FilamentParams
from ..model.quaternion import rotmat

COMPANION_FORMAT = "fila_petsc/xdmf_data/2"
VECTORS = ("tangent", "mu", "nu")          # the columns of R(q): the images of e_x, e_y, e_z


class XdmfError(ValueError):
    """A file that cannot be described: 'PATH: what is wrong (what is expected)'."""


def sidecar_paths(path, out=None):
    """(the XDMF file, its companion HDF5 file) for result file `path`: RUN.h5 -> RUN.xdmf, RUN.xdmf.h5."""
    xdmf = out or (path[:-3] if path.endswith(".h5") else path) + ".xdmf"
    return xdmf, xdmf + ".h5"


def write_xdmf(path, out=None):
    """Write the XDMF sidecar (and its companion) of the trajectory or branch file `path`; returns
    (xdmf path, number of frames). Nothing is changed in `path`."""
    xdmf, companion = sidecar_paths(path, out)
    frames = _read(path)
    n = frames["q"].shape[0]
    if not n:
        raise XdmfError(f"{path}: has no stored {frames['what']} (expected at least one)")
    folder = os.path.dirname(os.path.abspath(xdmf))
    companion_ref = os.path.relpath(os.path.abspath(companion), folder)
    R = rotmat(frames["q"])                                  # (n, N, 3, 3); an array's (n, M, N, 3, 3)
    M, N = frames["elements"], frames["q"].shape[-2]
    if "angles" in frames:                                   # each filament's frames into the lab
        R = np.einsum("mij,nmkjl->nmkil", np.array([turn(a) for a in frames["angles"]]), R)
    R = R.reshape(n, M * N, 3, 3)
    arrays = {"centres": frames["centres"].reshape(n, M * N, 3), **{name: R[..., k] for k, name in enumerate(VECTORS)}}
    names = frame_names(n)
    def fill(fh):
        fh.attrs["format"] = COMPANION_FORMAT
        fh.attrs["source"] = os.path.relpath(os.path.abspath(path), folder)
        fh.create_dataset("connectivity", data=np.arange(M * N, dtype=np.int64).reshape(M, N))
        for name, values in arrays.items():
            group = fh.create_group(name)
            for key, value in zip(names, values):
                group.create_dataset(key, data=np.ascontiguousarray(value, dtype=np.float64))
    # the companion first: an XDMF on disk always finds the data it names
    write_whole(companion, fill)
    tree = _document(frames, companion_ref, names)
    ET.indent(tree)
    tmp = temporary_name(xdmf)
    try:
        tree.write(tmp, encoding="utf-8", xml_declaration=True)
        os.replace(tmp, xdmf)
    except OSError as err:
        remove_if_present(tmp)
        raise failure(xdmf, err) from None
    return xdmf, n


def frame_names(n):
    """The companion's dataset names of frames 0..n-1 in each group: zero-padded, so they sort as frames."""
    width = max(6, len(str(n - 1)))
    return [f"{k:0{width}d}" for k in range(n)]


def _read(path):
    """The frames of a result file: {"q" (n, N, 4), "time" (n,), "centres" (n, N, 3), "scalars"
    {name: (n,)}, "time_name", "what"}."""
    if not os.path.isfile(path):
        raise XdmfError(f"{path}: no such file (expected a fila trajectory or branch file)")
    try:
        fh = h5py.File(path, "r")
    except OSError as err:
        raise XdmfError(f"{path}: not an HDF5 file, or a truncated one ({err})") from None
    with fh:
        fmt = plain(fh.attrs.get("format", ""))
        if fmt == TRAJECTORY:
            tr = fh["trajectory"]
            frames = {"q": tr["q"][()], "time": tr["t"][()], "time_name": "t [tau]", "what": "frames",
                      "centres": tr["centres"][()], "elements": 1, "scalars": {"step": tr["step"][()]}}
            if "array" in fh:             # one polyline per filament, each its energy
                angles = fh["array/angles"][()]
                frames.update(elements=len(angles), angles=angles, cells={
                    "curvature_energy": tr["curvature_energy"][()],
                    "filament": np.tile(np.arange(len(angles)), (len(tr["t"]), 1))})
            else:
                frames["scalars"]["curvature_energy"] = tr["curvature_energy"][()]
            return frames
        if fmt == BRANCH:
            params = FilamentParams(**{k: plain(v) for k, v in fh["params"].attrs.items()})
            keys = sorted(fh["points"])
            q = np.array([fh["points"][k]["q"][()] for k in keys])
            attrs = [fh["points"][k].attrs for k in keys]
            param = json.loads(fh.attrs["meta"])["param"]
            scalars = {"point": np.arange(len(keys)), param: [a["lam"] for a in attrs],
                       "T": [a["T"] for a in attrs], "n_unstable": [a["n_unstable"] for a in attrs],
                       "mean_bending_energy": [a.get("mean_bending_energy", np.nan) for a in attrs]}
            # no attribute without a value (T of a steady branch): VTK's XDMF2 reader reads "nan" as garbage
            scalars = {k: v for k, v in scalars.items() if not np.all(np.isnan(np.asarray(v, dtype=float)))}
            frames = {"q": q, "time": np.array([a["lam"] for a in attrs], dtype=float), "what": "points",
                      "time_name": param, "elements": 1, "scalars": scalars}
            if "array" in fh:             # one polyline per filament, at each point's own layout
                layout = ArrayLayout(fh["array/bases"][()], fh["array/angles"][()],
                                     float(fh["array"].attrs.get("cutoff", np.inf)))
                q = q.reshape(len(keys), layout.M, params.N, 4)
                centres = [FilamentArray(params, layout.scaled(a["lam"]) if param == SPACING else layout).positions(qk)
                           for a, qk in zip(attrs, q)]
                frames.update(q=q, centres=np.array(centres), elements=layout.M, angles=np.array(layout.angles),
                              cells={"filament": np.tile(np.arange(layout.M), (len(keys), 1))})
            else:
                frames["q"] = q = q.reshape(len(keys), params.N, 4)
                frames["centres"] = np.array([positions(params, qk) for qk in q]).reshape(len(keys), params.N, 3)
            return frames
    raise XdmfError(f"{path}: has format {fmt!r} (expected a trajectory file, format {TRAJECTORY}, or a branch "
                    f"file, format {BRANCH})")


def _document(frames, companion_ref, names):
    """The XDMF tree: one Uniform grid per frame in a Temporal collection, each array frame K's own dataset
    in the companion."""
    n, M, N = frames["q"].shape[0], frames["elements"], frames["q"].shape[-2]
    root = ET.Element("Xdmf", Version="3.0")
    series = ET.SubElement(ET.SubElement(root, "Domain"), "Grid", Name="filament", GridType="Collection",
                           CollectionType="Temporal")
    ET.SubElement(series, "Information", Name="time", Value=frames["time_name"])
    for k in range(n):
        grid = ET.SubElement(series, "Grid", Name=f"frame {k}", GridType="Uniform")
        ET.SubElement(grid, "Time", Value=f"{frames['time'][k]:.17g}")
        topology = ET.SubElement(grid, "Topology", TopologyType="Polyline", NumberOfElements=str(M),
                                 NodesPerElement=str(N))
        _hdf(topology, f"{companion_ref}:/connectivity", (M, N), "Int")
        _hdf(ET.SubElement(grid, "Geometry", GeometryType="XYZ"), f"{companion_ref}:/centres/{names[k]}",
             (M * N, 3))
        for name in VECTORS:
            attribute = ET.SubElement(grid, "Attribute", Name=name, AttributeType="Vector", Center="Node")
            _hdf(attribute, f"{companion_ref}:/{name}/{names[k]}", (M * N, 3))
        for name, values in frames.get("cells", {}).items():       # one value per filament
            attribute = ET.SubElement(grid, "Attribute", Name=name, AttributeType="Scalar", Center="Cell")
            row = np.asarray(values)[k]
            integer = np.issubdtype(row.dtype, np.integer)
            item = ET.SubElement(attribute, "DataItem", Format="XML", Dimensions=str(M),
                                 NumberType="Int" if integer else "Float", Precision="8")
            item.text = " ".join(str(int(x)) if integer else f"{float(x):.17g}" for x in row)
        for name, values in frames["scalars"].items():
            attribute = ET.SubElement(grid, "Attribute", Name=name, AttributeType="Scalar", Center="Grid")
            value = np.asarray(values)[k]
            integer = np.issubdtype(np.asarray(values).dtype, np.integer)
            item = ET.SubElement(attribute, "DataItem", Format="XML", Dimensions="1",
                                 NumberType="Int" if integer else "Float", Precision="8")
            item.text = str(int(value)) if integer else f"{float(value):.17g}"
    return ET.ElementTree(root)


def _hdf(parent, ref, shape, number="Float"):
    item = ET.SubElement(parent, "DataItem", Format="HDF", NumberType=number, Precision="8",
                         Dimensions=" ".join(map(str, shape)))
    item.text = ref
    return item
