"""What an FMU file holds, read once per file version: its FMI version, modelDescription.xml
(fmpy's reading and validation, the schema parsed once), and whether a host can load its binary
without crashing (a library for this platform, ELF extents, the GUID, pythonfmu's resources).
The contract (contract.py) decides what an FMU must offer; this module reads the archive, and
``replacing`` is how every FMU (or other build output) is written: whole or not at all."""
from __future__ import annotations

import contextlib
import functools
import os
import re
import shutil
import tempfile
import zipfile
from pathlib import Path


@contextlib.contextmanager
def replacing(dest):
    """A temporary path next to ``dest``, its own to this call, to write ``dest``'s new content
    to; it replaces ``dest`` atomically when the block ends (and is removed if the block fails).
    Concurrent writers never share a temporary file, and a reader sees the old file or the new
    one, never a part."""
    dest = Path(dest)
    fd, name = tempfile.mkstemp(prefix=f".{dest.name}.", suffix=".tmp", dir=dest.parent)
    os.close(fd)
    tmp = Path(name)
    try:
        yield tmp
        if dest.exists():
            shutil.copymode(dest, tmp)
        else:  # mkstemp's 0600: as a plain new file would be (the umask's)
            umask = os.umask(0)
            os.umask(umask)
            os.chmod(tmp, 0o666 & ~umask)
        os.replace(tmp, dest)
    finally:
        tmp.unlink(missing_ok=True)


@contextlib.contextmanager
def rewritten(fmu):
    """(source, new) zip files of ``fmu``: what is written to ``new`` replaces ``fmu`` when the
    block ends (``replacing``)."""
    with replacing(fmu) as tmp, zipfile.ZipFile(fmu) as src, \
            zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as dst:
        yield src, dst


def platform_binary(model_identifier: str, fmi_version: str = "2.0") -> str:
    """The binary a host loads here (FMI 3.0 names the platform folder differently)."""
    from fmpy import platform, platform_tuple, sharedLibraryExtension

    folder = platform_tuple if str(fmi_version).startswith("3") else platform
    return f"binaries/{folder}/{model_identifier}{sharedLibraryExtension}"


#: FMI 3.0 type names -> the FMI 2.0 names the contract, the master and the SSP use (a Float64
#: is a C double like a Real, an Int32 a 32-bit int like an Integer); FMI 3.0's other types have
#: no FMI 2.0 twin and keep their names, so the contract refuses them by type
FMI2_TYPE_NAMES = {"Float64": "Real", "Int32": "Integer"}


def fmi_version(path: Path) -> str | None:
    """fmiVersion of the FMU's modelDescription.xml, read before any FMI-version-specific parser."""
    return peek(path)[0]


def _per_file_version(read):
    """``read(path, *args)``, cached per file version (resolved path, mtime, size) and process:
    the contract check, the master and every set-up of a sweep worker share one reading."""
    cached = functools.lru_cache(maxsize=64)(lambda path, _mtime, _size, *args: read(path, *args))

    @functools.wraps(read)
    def per_version(path, *args):
        stat = Path(path).stat()
        return cached(str(Path(path).resolve()), stat.st_mtime_ns, stat.st_size, *args)

    return per_version


@_per_file_version
def peek(path: str) -> tuple[str | None, bytes, tuple[str, ...]]:
    """(fmiVersion or None if unreadable, modelDescription.xml, member names): one archive opening."""
    import xml.etree.ElementTree as ET

    try:
        with zipfile.ZipFile(path) as z:
            xml = z.read("modelDescription.xml")
            return ET.fromstring(xml).get("fmiVersion"), xml, tuple(z.namelist())
    except (zipfile.BadZipFile, KeyError, ET.ParseError):
        return None, b"", ()


@functools.lru_cache(maxsize=None)
def _schema(fmi_version: str):
    """The XML schema fmpy validates a modelDescription of this FMI version against, parsed once
    (fmpy's read_model_description(validate=True) parses it at every call, ~1 ms)."""
    import os

    import fmpy.model_description
    from lxml import etree

    here = os.path.dirname(fmpy.model_description.__file__)
    name = {"1.0": ("fmi1", "fmiModelDescription.xsd"), "2.0": ("fmi2", "fmi2ModelDescription.xsd")}
    return etree.XMLSchema(file=os.path.join(here, "schema",
                                             *name.get(fmi_version, ("fmi3", "fmi3ModelDescription.xsd"))))


def read_model_description(path: Path, validate: bool = True):
    """(fmpy's ModelDescription, problems): with ``validate``, the problems are those of fmpy's
    read_model_description(validate=True), schema then semantics; without, fmpy's reading of
    the description's bytes (``description_cache``: kept between processes)."""
    return _read_model_description(path, validate)


@_per_file_version
def _read_model_description(path: str, validate: bool):
    if not validate:  # the bytes peek read, through the cache of fmpy's readings
        from . import description_cache

        return _fmi2_type_names(description_cache.read(peek(path)[1])), ()
    from fmpy import read_model_description as fmpy_read
    from fmpy import validation
    from lxml import etree

    md = fmpy_read(path, validate=False)
    schema = _schema(md.fmiVersion)
    with zipfile.ZipFile(path) as zf, zf.open("modelDescription.xml") as xml:
        root = etree.parse(xml).getroot()
    if not schema.validate(root):
        return _fmi2_type_names(md), tuple(
            f"{e.level_name} (line {e.line}, column {e.column}): {e.message}"
            for e in schema.error_log)
    problems = tuple(validation.validate_model_description(md))
    return _fmi2_type_names(md), problems


def _fmi2_type_names(md):
    """An FMI 3.0 description's Float64 and Int32 variables under their FMI 2.0 names (in place,
    after fmpy's validation saw them as they are; ``md.fmiVersion`` still says 3.0)."""
    if str(md.fmiVersion).startswith("3"):
        for var in md.modelVariables:
            var.type = FMI2_TYPE_NAMES.get(var.type, var.type)
    return md


def fmpy_problems(path: Path, names: bool = True) -> list[str]:
    """fmpy's validation of the FMU (``fmpy validate``): schema, semantics, model structure and,
    with ``names``, the variable-name grammar (that part alone costs ~90 ms per FMU)."""
    from fmpy.validation import validate_fmu

    if names:
        return validate_fmu(str(path))
    try:
        return list(read_model_description(path)[1])
    except Exception as exc:
        return [str(exc)]


#: the first bytes of a shared library, per platform family (fmpy's platform names)
_LIBRARY_MAGIC = {"linux": (b"\x7fELF",), "win": (b"MZ",),
                  "darwin": (b"\xcf\xfa\xed\xfe", b"\xce\xfa\xed\xfe", b"\xca\xfe\xba\xbe")}
# a GUID's tail after its first 8 hex digits: starting with a literal "-" lets the regex engine
# skip ahead to each "-" (twice as fast over a binary of megabytes as a leading character class)
_GUID_TAIL = re.compile(rb"(?<=[0-9a-fA-F]{8})-[0-9a-fA-F]{4}-[0-9a-fA-F]{4}-[0-9a-fA-F]{4}-"
                        rb"[0-9a-fA-F]{12}")


def _guids(data: bytes) -> set[str]:
    """Every GUID written in ``data`` (as written, no braces)."""
    return {data[m.start() - 8:m.end()].decode() for m in _GUID_TAIL.finditer(data)}


def archive_problems(path: Path, md, binary: str, members) -> list[str]:
    """What would crash or fool the host at load: a binary that is not a library for this
    platform (or fails its CRC), a GUID the binary does not know, a pythonfmu FMU without its
    resources or slave script (pythonfmu 0.7 dies by SIGSEGV on those)."""
    from fmpy import platform

    problems = []
    try:
        with zipfile.ZipFile(path) as z:
            data = z.read(binary)  # checks the CRC too
            magic = next(v for k, v in _LIBRARY_MAGIC.items() if platform.startswith(k))
            if not data.startswith(magic):
                problems.append(f"{binary}: not a shared library for this platform "
                                f"(starts with {data[:4]!r})")
            elif data.startswith(b"\x7fELF"):
                problems += [f"{binary}: {p}" for p in _elf_problems(data)]
            # the GUID itself first (a memmem); scanning megabytes for every GUID costs ~30 ms.
            # A host passes the description's GUID and a binary that records one compares it
            # as a string (strcmp): another case or braces are another GUID
            want = md.guid or ""
            found = bool(want) and want.encode() in data
            guids = set() if found else _guids(data)
            if guids:
                problems.append(f"guid {md.guid!r} in modelDescription.xml is not the one its "
                                f"binary was built with ({sorted(guids)[0]!r})")
            if (md.generationTool or "").lower().startswith("pythonfmu"):
                problems += _pythonfmu_problems(z, members)
    except (zipfile.BadZipFile, OSError, EOFError, StopIteration, ValueError,
            NotImplementedError, RuntimeError) as exc:
        problems.append(f"archive cannot be read ({exc or type(exc).__name__})")
    except Exception as exc:  # noqa: BLE001 - zlib.error and kin: a damaged archive
        problems.append(f"archive cannot be read ({type(exc).__name__}: {exc})")
    return problems


def _elf_problems(data: bytes) -> list[str]:
    """A cut or damaged ELF file: dlopen maps its segments and the process dies by SIGBUS when
    one lies beyond the end of the file, so check the headers' extents first."""
    import struct

    if len(data) < 64 or data[4] not in (1, 2) or data[5] not in (1, 2):
        return ["not a valid ELF file (header cut short or unknown class)"]
    wide, end = data[4] == 2, "<" if data[5] == 1 else ">"
    try:
        if wide:
            phoff, shoff = struct.unpack_from(end + "QQ", data, 32)
            phentsize, phnum, shentsize, shnum = struct.unpack_from(end + "HHHH", data, 54)
        else:
            phoff, shoff = struct.unpack_from(end + "II", data, 28)
            phentsize, phnum, shentsize, shnum = struct.unpack_from(end + "HHHH", data, 42)
        if phoff + phnum * phentsize > len(data) or shoff + shnum * shentsize > len(data):
            return [f"ELF headers beyond the end of the file ({len(data)} bytes): cut short?"]
        for i in range(phnum):
            at = phoff + i * phentsize
            if wide:
                _, _, offset, _, _, filesz = struct.unpack_from(end + "IIQQQQ", data, at)
            else:
                _, offset, _, _, filesz = struct.unpack_from(end + "IIIII", data, at)
            if offset + filesz > len(data):
                return [f"ELF segment {i} ends at byte {offset + filesz}, beyond the end of the "
                        f"file ({len(data)} bytes): cut short?"]
    except struct.error:
        return ["not a valid ELF file (headers cut short)"]
    return []


def _pythonfmu_problems(z: zipfile.ZipFile, members) -> list[str]:
    import ast

    if "resources/slavemodule.txt" not in members:
        return ["a pythonfmu FMU without resources/slavemodule.txt (its slave script's name)"]
    module = z.read("resources/slavemodule.txt").decode("utf-8", "replace").strip()
    script = f"resources/{module}.py"
    if not re.fullmatch(r"[A-Za-z_][A-Za-z0-9_]*", module) or script not in members:
        return [f"a pythonfmu FMU whose slave script {script} is missing"]
    try:
        ast.parse(z.read(script))
    except (SyntaxError, ValueError) as exc:
        return [f"slave script {script} is not valid Python ({exc})"]
    return []
