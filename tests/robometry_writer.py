"""Write robot logs in the on-disk layout of the YARP robot logger (robometry, MATLAB v7.3 .mat).

Example:
    >>> import numpy as np, tempfile, os
    >>> from robometry_writer import LogChannel, write_robot_log
    >>> t = 1.7e9 + np.arange(5) / 100.0
    >>> path = os.path.join(tempfile.mkdtemp(), "robot_logger_device_2024_01_01_00_00_00.mat")
    >>> _ = write_robot_log(path, [LogChannel("joints_state::positions", t, np.zeros((5, 2)),
    ...                                       ("neck_pitch", "neck_roll"))],
    ...                     yarp_robot_name="ergoCubSN001")
    >>> open(path, "rb").read(10)
    b'MATLAB 7.3'

A test helper, not part of the library. It reproduces what the logger (robometry's
``BufferManager::saveToFile`` through matio-cpp and matio) puts on disk, as documented by the
logger's format specification (``v0.0.1`` .. ``v0.1.1``) and as robot-log-visualizer reads it:

* a 512-byte HDF5 user block whose first 128 bytes are the MATLAB header (116 bytes of text
  ``MATLAB 7.3 MAT-file, ...``, 8 bytes of subsystem offset, version ``0x0200``, ``IM``);
* at the top level the root struct (``robot_logger_device`` unless tagged) and, from format
  ``0.1.0`` on, a ``version`` char array;
* structs are HDF5 groups with the attribute ``MATLAB_class = "struct"`` and ``MATLAB_fields``
  (one variable-length array of single characters per field name); a channel without samples
  is a struct without fields;
* every leaf (channel) is a struct with ``data`` (MATLAB ``n x 1 x N``, so h5py shape
  ``(N, 1, n)``), ``timestamps`` (MATLAB ``N x 1`` double, h5py ``(1, N)``), ``dimensions``
  (MATLAB ``3 x 1`` uint64, h5py ``(1, 3)``), ``elements_names`` and, optionally,
  ``units_of_measure`` (cells, h5py ``(1, n)``, as robot-log-visualizer indexes them with
  ``[0]``), ``name`` (char);
* the root has ``description_list`` (cell of char, MATLAB ``n x 1``) and ``yarp_robot_name``;
* char arrays are uint16 (UTF-16 code units) of MATLAB shape ``1 x len`` (h5py ``(len, 1)``)
  with ``MATLAB_class = "char"`` and ``MATLAB_int_decode = 2``; an empty char array is MATLAB's
  empty-array form (its dimensions as uint64 with ``MATLAB_empty = 1``);
* cells are datasets of HDF5 object references (``MATLAB_class = "cell"``) into the ``#refs#``
  group, where each element is stored.

``compression="gzip"`` stores numeric datasets chunked and deflated the way matio does when
the logger enables compression (chunks of at most 4096 elements, along time first).
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import h5py
import numpy as np

MAT_HEADER_BYTES = 128
USER_BLOCK_BYTES = 512
_REF = h5py.ref_dtype
#: MATLAB numeric classes and their numpy types.
MATLAB_CLASSES = {
    "double": "float64",
    "single": "float32",
    "uint64": "uint64",
    "uint32": "uint32",
    "int64": "int64",
    "int32": "int32",
    "uint8": "uint8",
}


@dataclass
class LogChannel:
    """One logger channel: ``path`` like ``joints_state::positions``, samples at ``timestamps``.

    ``data`` is (N, n) (one row per sample; (N,) is taken as n = 1). ``elements_names`` default
    to the logger's ``element_0``, ``element_1``, .... ``mclass`` is the MATLAB numeric class
    (``double`` for vectors, ``uint32`` for camera frame indices).
    """

    path: str
    timestamps: np.ndarray
    data: np.ndarray
    elements_names: Sequence[str] | None = None
    mclass: str = "double"
    units: Sequence[str] | None = None


def mat_header(text: str | None = None) -> bytes:
    """The 128-byte MATLAB v7.3 header: 116 bytes of text, 8 of subsystem offset, version, ``IM``."""
    if text is None:
        text = (
            "MATLAB 7.3 MAT-file, Platform: GLNXA64, Created on: "
            f"{time.strftime('%a %b %d %H:%M:%S %Y', time.gmtime(0))} HDF5 schema 1.00 ."
        )
    raw = text.encode("ascii")[:116].ljust(116, b" ")
    return raw + b"\x00" * 8 + (0x0200).to_bytes(2, "little") + b"IM"


class _MatWriter:
    """Writes MATLAB v7.3 variables into an open h5py file (matio's conventions)."""

    def __init__(self, f: h5py.File, compression: str | None) -> None:
        self.f = f
        self.compression = compression
        self._refs: h5py.Group | None = None
        self._count = 0

    @property
    def refs(self) -> h5py.Group:
        if self._refs is None:
            self._refs = self.f.create_group("#refs#")
        return self._refs

    @staticmethod
    def _cls(obj, name: str) -> None:
        obj.attrs["MATLAB_class"] = np.bytes_(name)

    def _chunks(self, shape: tuple[int, ...]) -> tuple[int, ...] | None:
        """matio's chunk shape: up to 4096 elements, filled along the first (h5py) axis first."""
        if self.compression is None or 0 in shape:
            return None
        chunk, size = [], 1
        for d in shape:
            c, j = 1, 4096 // size
            while j > 1:
                if d >= j:
                    c = j
                    break
                j >>= 1
            chunk.append(c)
            size *= c
        return tuple(chunk)

    def empty(self, parent: h5py.Group, name: str, mclass: str, mdims=(0, 0)) -> h5py.Dataset:
        ds = parent.create_dataset(name, data=np.asarray(mdims, dtype=np.uint64))
        self._cls(ds, mclass)
        ds.attrs["MATLAB_empty"] = np.uint8(1)
        return ds

    def char(self, parent: h5py.Group, name: str, text: str) -> h5py.Dataset:
        if text == "":
            ds = self.empty(parent, name, "char")
        else:
            units = np.frombuffer(text.encode("utf-16-le"), dtype="<u2")
            ds = parent.create_dataset(name, data=units.reshape(-1, 1))  # MATLAB 1 x len
        self._cls(ds, "char")
        ds.attrs["MATLAB_int_decode"] = np.int32(2)
        return ds

    def numeric(
        self, parent: h5py.Group, name: str, array: np.ndarray, mclass: str
    ) -> h5py.Dataset:
        """``array`` already in h5py (reversed MATLAB) order."""
        arr = np.ascontiguousarray(array, dtype=np.dtype(MATLAB_CLASSES[mclass]))
        chunks = self._chunks(arr.shape)
        ds = parent.create_dataset(
            name, data=arr, chunks=chunks, compression=self.compression if chunks else None
        )
        self._cls(ds, mclass)
        return ds

    def cell_of_char(
        self, parent: h5py.Group, name: str, texts: Sequence[str], h5shape: tuple[int, int]
    ) -> h5py.Dataset:
        refs = np.empty(len(texts), dtype=_REF)
        for i, s in enumerate(texts):
            label = format(self._count, "x")
            self._count += 1
            refs[i] = self.char(self.refs, label, s).ref
        ds = parent.create_dataset(name, data=refs.reshape(h5shape), dtype=_REF)
        self._cls(ds, "cell")
        return ds

    def struct(self, parent: h5py.Group, name: str, fields: Sequence[str]) -> h5py.Group:
        g = parent.create_group(name)
        self._cls(g, "struct")
        if fields:
            names = np.empty(len(fields), dtype=h5py.vlen_dtype(np.dtype("S1")))
            for i, fname in enumerate(fields):
                names[i] = np.array(list(fname), dtype="S1")
            g.attrs["MATLAB_fields"] = names
        return g


def _tree(channels: Sequence[LogChannel], empty: Sequence[str]) -> dict:
    tree: dict = {}
    for key, ch in [(c.path, c) for c in channels] + [(p, None) for p in empty]:
        parts = key.replace("/", "::").split("::")
        node = tree
        for p in parts[:-1]:
            node = node.setdefault(p, {})
            if not isinstance(node, dict):
                raise ValueError(f"channel {key!r} nests under another channel")
        if parts[-1] in node:
            raise ValueError(f"channel {key!r} given twice")
        node[parts[-1]] = ch
    return tree


def write_robot_log(
    path: str | Path,
    channels: Sequence[LogChannel],
    *,
    root: str = "robot_logger_device",
    yarp_robot_name: str = "package://ergoCub/robots/ergoCubSN001/model.urdf",
    description_list: Sequence[str] | None = None,
    version: str | None = "0.1.1",
    empty_channels: Sequence[str] = (),
    units_of_measure: bool = True,
    compression: str | None = None,
    header_text: str | None = None,
) -> Path:
    """Write a robot log ``.mat`` in the logger's layout; returns the path.

    ``empty_channels`` are created without samples (a struct without fields, as the logger
    stores a channel that never received data, e.g. camera channels in video mode before
    format 0.1.0). ``version=None`` writes a format ``0.0.1`` file (no ``version`` variable).
    """
    path = Path(path)
    tree = _tree(channels, empty_channels)
    with h5py.File(path, "w", userblock_size=USER_BLOCK_BYTES, libver="earliest") as f:
        w = _MatWriter(f, compression)
        root_fields = (
            (["description_list"] if description_list else []) + ["yarp_robot_name"] + list(tree)
        )
        g = w.struct(f, root, root_fields)
        if description_list:
            w.cell_of_char(
                g, "description_list", list(description_list), (1, len(description_list))
            )
        w.char(g, "yarp_robot_name", yarp_robot_name)

        def emit(parent: h5py.Group, name: str, node) -> None:
            if node is None:
                w.struct(parent, name, [])
                return
            if isinstance(node, dict):
                sub = w.struct(parent, name, list(node))
                for k, v in node.items():
                    emit(sub, k, v)
                return
            ch: LogChannel = node
            t = np.asarray(ch.timestamps, dtype=np.float64).ravel()
            data = np.asarray(ch.data)
            data = data.reshape(len(data), -1) if data.ndim != 2 else data
            if data.shape[0] != len(t):
                raise ValueError(
                    f"channel {ch.path!r}: {data.shape[0]} samples for {len(t)} timestamps"
                )
            n = data.shape[1]
            names = (
                list(ch.elements_names)
                if ch.elements_names is not None
                else [f"element_{i}" for i in range(n)]
            )
            if len(names) != n:
                raise ValueError(f"channel {ch.path!r}: {len(names)} names for {n} elements")
            fields = ["data", "dimensions", "elements_names", "name", "timestamps"]
            if units_of_measure:
                fields.insert(4, "units_of_measure")
            leaf = w.struct(parent, name, fields)
            w.numeric(leaf, "data", data.reshape(len(t), 1, n), ch.mclass)  # MATLAB n x 1 x N
            w.numeric(leaf, "dimensions", np.array([[n, 1, len(t)]]), "uint64")  # MATLAB 3 x 1
            w.cell_of_char(leaf, "elements_names", names, (1, n))
            if units_of_measure:
                units = list(ch.units) if ch.units is not None else ["n.d."] * n
                w.cell_of_char(leaf, "units_of_measure", units, (1, n))
            w.char(leaf, "name", name)
            w.numeric(leaf, "timestamps", t.reshape(1, -1), "double")  # MATLAB N x 1

        for k, v in tree.items():
            emit(g, k, v)
        if version is not None:
            w.char(f, "version", version)
    with open(path, "r+b") as fh:
        fh.write(mat_header(header_text))
    return path
