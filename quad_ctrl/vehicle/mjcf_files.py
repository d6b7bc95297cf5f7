"""Reading a vehicle's MJCF and every file it names, bounded, so MuJoCo opens no file itself.

quad_ctrl walks the include and asset tree: the model file, each ``<include file>`` (nested, a
path taken from the including file's folder), and each mesh, texture (``file`` and the six cube
faces), height field and skin file (taken from the model file's folder and ``<compiler>``
``meshdir`` / ``texturedir`` / ``assetdir``). Every file is read with the one bounded
regular-file reader (:func:`quad_ctrl.resources.read_regular`): a FIFO, a device such as
``/dev/zero``, a socket or a folder is refused without reading, and so is a file over
:data:`MAX_FILE_BYTES` (checked with fstat before reading, so an 8 GB sparse file is refused at
once) or a tree over :data:`MAX_TOTAL_BYTES` in total. The model is then parsed from the text
read (``mujoco.MjSpec.from_string(xml, include=..., assets=...)``).

MuJoCo's in-memory loader tells included files and assets apart by their base names only, so
two different files with the same base name are refused (rename one); a missing include is
refused, a missing asset is left out (:func:`quad_ctrl.vehicle.mjcf._drop_missing_assets`
drops it if no mass depends on it, and refuses otherwise).
"""

from __future__ import annotations

import hashlib
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path, PurePosixPath

from quad_ctrl.errors import ConfigError, escape_text

__all__ = ["MAX_FILE_BYTES", "MAX_INCLUDE_DEPTH", "MAX_TOTAL_BYTES", "MjcfFiles", "read_mjcf"]

#: largest vehicle file (the MJCF, an include, a mesh or a texture) [bytes]: 64 MiB
MAX_FILE_BYTES = 64 * 2**20
#: largest total of a vehicle's files [bytes]: 256 MiB
MAX_TOTAL_BYTES = 256 * 2**20
#: deepest chain of nested ``<include>`` elements
MAX_INCLUDE_DEPTH = 16

#: asset elements and their file attributes, with the compiler folder they are taken from
_ASSET_FILES = {
    "mesh": (("file",), "meshdir"),
    "hfield": (("file",), "meshdir"),
    "skin": (("file",), "meshdir"),
    "texture": (
        ("file", "fileright", "fileleft", "fileup", "filedown", "filefront", "fileback"),
        "texturedir",
    ),
}


@dataclass
class MjcfFiles:
    """What was read of one vehicle file tree (all text and bytes MuJoCo will see).

    Attributes:
        path: the model file.
        xml: its text.
        includes: included files' bytes by base name (MuJoCo's key).
        assets: asset files' bytes by base name (MuJoCo's key).
        asset_paths: every asset file named, by base name, where it was looked for.
        sha256: SHA-256 of the model text then every include, depth first (``vehicle.sha256``).
        total_bytes: bytes read.
        text_paths: the model file and every include read, in the order hashed.
        files_sha256: SHA-256 of every byte MuJoCo reads: the model text, then each include
            and each asset read, by base name (the compiled-model cache's key,
            :mod:`quad_ctrl.vehicle.model_cache`).
    """

    path: Path
    xml: str = ""
    includes: dict[str, bytes] = field(default_factory=dict)
    assets: dict[str, bytes] = field(default_factory=dict)
    asset_paths: dict[str, Path] = field(default_factory=dict)
    sha256: str = ""
    total_bytes: int = 0
    text_paths: list[Path] = field(default_factory=list)
    files_sha256: str = ""


def _parse(blob: bytes, path: Path) -> ET.Element:
    if b"<!DOCTYPE" in blob or b"<!ENTITY" in blob:
        raise ConfigError(
            f"{escape_text(path)}: not a valid MJCF file: a DOCTYPE or ENTITY declaration "
            "(MJCF has none; quad_ctrl does not expand entities)"
        )
    try:
        return ET.fromstring(blob)
    except ET.ParseError as exc:
        raise ConfigError(f"{escape_text(path)}: not a valid MJCF file: XML error: {exc}") from None
    except RecursionError:
        raise ConfigError(f"{escape_text(path)}: not a valid MJCF file: nested too deep") from None


class _Reader:
    def __init__(self, root: Path, with_assets: bool) -> None:
        self.files = MjcfFiles(path=root)
        self.root_dir = root.parent
        self.with_assets = with_assets
        self.hash = hashlib.sha256()
        self.include_paths: dict[str, Path] = {}
        self.asset_refs: list[tuple[str, str, str]] = []  # (element, attribute value, folder key)
        self.dirs: dict[str, str] = {}

    def read(self, path: Path, what: str) -> bytes:
        from quad_ctrl.resources import read_regular

        left = MAX_TOTAL_BYTES - self.files.total_bytes
        if left <= 0:
            raise ConfigError(
                f"{escape_text(path)}: the vehicle's files exceed {MAX_TOTAL_BYTES} bytes "
                f"(256 MiB) in total; not read"
            )
        cap = min(MAX_FILE_BYTES, left)
        label = (
            what if cap == MAX_FILE_BYTES else f"{what} (of the 256 MiB a vehicle's files share)"
        )
        blob = read_regular(path, label, cap)
        self.files.total_bytes += len(blob)
        return blob

    def walk(self, path: Path, blob: bytes, chain: tuple[Path, ...]) -> None:
        self.hash.update(blob)
        self.files.text_paths.append(path)
        root = _parse(blob, path)
        for el in root.iter():
            tag = el.tag if isinstance(el.tag, str) else ""
            if tag == "include":
                self.include(path, el.get("file"), chain)
            elif tag == "compiler":
                for key in ("meshdir", "texturedir", "assetdir"):
                    if el.get(key) is not None:
                        self.dirs[key] = str(el.get(key))
            elif tag == "model" and el.get("file") is not None:
                raise ConfigError(
                    f"{escape_text(path)}: <model file={el.get('file')!r}> (attaching another "
                    "MJCF) is not supported for vehicles; include the file instead"
                )
            elif tag in _ASSET_FILES:
                attrs, folder = _ASSET_FILES[tag]
                for a in attrs:
                    if el.get(a):
                        self.asset_refs.append((tag, str(el.get(a)), folder))

    def include(self, parent: Path, name: str | None, chain: tuple[Path, ...]) -> None:
        src = escape_text(parent)
        if not name:
            raise ConfigError(f"{src}: <include> without a file attribute")
        p = Path(name) if Path(name).is_absolute() else parent.parent / name
        p = Path(p).absolute()
        if len(chain) >= MAX_INCLUDE_DEPTH:
            raise ConfigError(
                f"{src}: includes nested deeper than {MAX_INCLUDE_DEPTH} levels ({name!r})"
            )
        if p in chain:
            raise ConfigError(f"{src}: <include file={name!r}> includes itself (a cycle)")
        key = PurePosixPath(name).name
        known = self.include_paths.get(key)
        if known is not None and known != p:
            raise ConfigError(
                f"{src}: included files {escape_text(known)} and {escape_text(p)} share the base "
                f"name {key!r}, which MuJoCo's in-memory loader cannot tell apart; rename one"
            )
        try:
            blob = self.read(p, "MJCF include file")
        except ConfigError as exc:
            raise ConfigError(f"{exc} (<include file={name!r}> in {src})") from None
        self.include_paths[key] = p
        self.files.includes[key] = blob
        self.walk(p, blob, (*chain, p))

    def assets(self) -> None:
        for tag, name, folder in self.asset_refs:
            sub = self.dirs.get(folder, self.dirs.get("assetdir", ""))
            p = Path(name) if Path(name).is_absolute() else self.root_dir / sub / name
            p = p.absolute()
            key = PurePosixPath(name).name
            known = self.files.asset_paths.get(key)
            if known is not None:
                if known != p:
                    raise ConfigError(
                        f"{escape_text(self.files.path)}: asset files {escape_text(known)} and "
                        f"{escape_text(p)} share the base name {key!r}, which MuJoCo's "
                        "in-memory loader cannot tell apart; rename one"
                    )
                continue
            self.files.asset_paths[key] = p
            if not self.with_assets:
                continue
            try:
                self.files.assets[key] = self.read(p, f"{tag} asset file")
            except ConfigError as exc:
                if p.exists() or p.is_symlink():  # there, but a FIFO, a device, too large
                    raise ConfigError(
                        f"{exc} (<{tag} file={name!r}> of {escape_text(self.files.path)})"
                    ) from None
                del exc  # missing: dropped or refused by the caller, by the element's role


def read_mjcf(path: str | Path, *, assets: bool = True) -> MjcfFiles:
    """Read the model file, its includes and (``assets``) its asset files, all bounded.

    Raises:
        ConfigError: naming the file: not a regular file, over a size cap, not UTF-8 or not
            XML, a missing or cyclic include, two files sharing a base name.
    """
    root = Path(path).absolute()
    r = _Reader(root, assets)
    blob = r.read(root, "vehicle MJCF file")
    try:
        r.files.xml = blob.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ConfigError(
            f"{escape_text(root)}: not UTF-8 text (byte {exc.start}: {exc.reason})"
        ) from None
    r.walk(root, blob, (root,))
    r.assets()
    r.files.sha256 = r.hash.hexdigest()
    everything = hashlib.sha256(b"xml\0%d\0" % len(blob) + blob)
    for kind, named in ((b"include", r.files.includes), (b"asset", r.files.assets)):
        for name in sorted(named):
            data = named[name]
            everything.update(b"\0%s\0%s\0%d\0" % (kind, name.encode(), len(data)) + data)
    r.files.files_sha256 = everything.hexdigest()
    return r.files
