"""Write a composed `MjSpec` as one MJCF file that MuJoCo's own tools open, with its meshes beside it.

`MjSpec.to_xml` writes the model; the meshes the cell generates (mandrel domes, mesh mandrels: vertex and
face lists in the spec) go to binary STL files in a folder beside the XML, ``<stem>_meshes/``, which the
XML names as its ``meshdir``. STL stores 32-bit floats, as MuJoCo stores mesh vertices, so no digit is lost.
"""

from __future__ import annotations

import contextlib
import ctypes
import os
import tempfile
import xml.etree.ElementTree as ET
from collections.abc import Iterable, Iterator
from pathlib import Path

import mujoco
import numpy as np
import trimesh

from cell.errors import ConfigError, ModelError
from cell.output import atomic_dir

#: The first comment of every file `write` makes: only such a file is ever replaced.
MARK = "written by cell scene"
#: Significant digits of the numbers in the written XML (a double's round trip).
DIGITS = 17
#: MuJoCo versions whose private XML-precision hook takes an int (the number of significant digits), each
#: checked: it sets and reads back 17 digits, and a written cell round-trips its body poses to 1e-9 m.
_PRECISION_HOOK_VERSIONS = ("4.0.", "4.2.")


def meshes_dir(path: Path) -> Path:
    """The mesh folder that goes with the MJCF file `path`: ``<stem>_meshes`` beside it."""
    return path.with_name(f"{path.stem}_meshes")


@contextlib.contextmanager
def _full_precision() -> Iterator[bool]:
    """Make `MjSpec.to_xml` write `DIGITS` significant digits instead of its default 6.

    MuJoCo has no public switch for this; its tests use the library's exported
    ``_mjPRIVATE__set_xml_precision``. Its signature differs between releases, so it is called only on
    the releases where it was checked (`_PRECISION_HOOK_VERSIONS`). Yields whether it is in force.
    """
    if not mujoco.__version__.startswith(_PRECISION_HOOK_VERSIONS):
        yield False
        return
    libs = sorted(Path(mujoco.__file__).parent.glob("libmujoco.so*"))
    if not libs:
        yield False
        return
    lib = ctypes.CDLL(str(libs[0]))  # the library mujoco already loaded: the same process-wide state
    getter, setter = lib._mjPRIVATE__get_xml_precision, lib._mjPRIVATE__set_xml_precision
    getter.restype, getter.argtypes = ctypes.c_int, []
    setter.restype, setter.argtypes = None, [ctypes.c_int]
    previous = getter()
    setter(DIGITS)
    try:
        yield True
    finally:
        setter(previous)


def to_xml(spec: mujoco.MjSpec) -> tuple[str, bool]:
    """`spec.to_xml()` at full precision where this MuJoCo allows it. Returns (xml, full precision)."""
    with _full_precision() as full:
        return spec.to_xml(), full


def _check_target(path: Path) -> None:
    """Refuse an `--out` that is not a new .xml file or one this module wrote."""
    if path.suffix.lower() != ".xml":
        raise ConfigError(None, "--out", str(path), "a file name ending in .xml")
    if path.is_symlink() or path.is_dir():
        raise ConfigError(None, "--out", str(path), "a new .xml file or one `cell scene` wrote")
    if path.exists():
        try:
            head = path.read_text(errors="replace")[:400]
        except OSError:
            head = ""
        if MARK not in head:
            raise ConfigError(None, "--out", str(path), "a new .xml file or one `cell scene` wrote")


def _externalise_meshes(root: ET.Element, folder: Path, meshdir: str) -> list[str]:
    """Move every vertex/face mesh of the MJCF tree into an STL file in `folder`, which the XML names as
    `meshdir`; return the file names."""
    names: list[str] = []
    for mesh in root.iter("mesh"):
        if "vertex" not in mesh.attrib or "face" not in mesh.attrib or "normal" in mesh.attrib:
            continue  # only plain vertex/face meshes: anything else stays as MuJoCo wrote it
        vertices = np.array(mesh.attrib.pop("vertex").split(), dtype=float).reshape(-1, 3)
        faces = np.array(mesh.attrib.pop("face").split(), dtype=int).reshape(-1, 3)
        name = f"{mesh.get('name', f'mesh{len(names)}').replace('/', '.')}.stl"
        trimesh.Trimesh(vertices, faces, process=False).export(folder / name, file_type="stl")
        mesh.set("file", name)
        names.append(name)
    if names:
        compiler = root.find("compiler")
        if compiler is None:
            compiler = ET.Element("compiler")
            root.insert(0, compiler)
        if compiler.get("meshdir"):
            raise ModelError(f"the spec has its own meshdir {compiler.get('meshdir')!r}; cannot write its meshes")
        compiler.set("meshdir", meshdir)
    return names


def write(spec: mujoco.MjSpec, path: str | Path, *, inputs: Iterable[str | Path] = ()) -> tuple[Path, list[Path]]:
    """Write a compiled `spec` to the MJCF file `path`, its generated meshes to `meshes_dir(path)`.

    Args:
        spec: A spec that compiles.
        path: The .xml file; replaced only if `write` made it.
        inputs: Input files of the command (a mesh folder that holds one is refused).

    Returns:
        The XML file and the mesh files written.

    Raises:
        ConfigError: `path` is not a .xml name, or exists and was not written by `cell scene`.
        ModelError: The spec carries a ``meshdir`` of its own.
    """
    path = Path(os.path.abspath(path))
    _check_target(path)
    text, full = to_xml(spec)
    root = ET.fromstring(text)
    root.insert(0, ET.Comment(f" {MARK}, MuJoCo {mujoco.__version__} "))
    mesh_files: list[Path] = []
    if any("vertex" in m.attrib for m in root.iter("mesh")):
        with atomic_dir(meshes_dir(path), inputs=inputs, command="cell scene") as tmp:
            names = _externalise_meshes(root, tmp, meshes_dir(path).name)
        mesh_files = [meshes_dir(path) / n for n in names]
    if not full:
        root.insert(1, ET.Comment(" numbers written by MuJoCo with 6 significant digits "))
    ET.indent(root)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp_name = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".partial", dir=path.parent)
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as fh:
            fh.write(ET.tostring(root, encoding="unicode") + "\n")
        os.replace(tmp_name, path)
    finally:
        if os.path.exists(tmp_name):
            os.unlink(tmp_name)
    return path, mesh_files
