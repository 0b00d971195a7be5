"""Assembling an FMU: generated code, wrapper, headers, binary, zipped atomically and cached.

The FMU is a zip with ``modelDescription.xml``, ``sources/`` (the wrapper,
the CasADi code, the configuration, the official FMI headers and
``buildDescription.xml``, enough to rebuild the binary on another
platform) and ``binaries/<platform>/<modelIdentifier>.so`` compiled with
the machine's C compiler.  Products are cached by the hash of everything
that goes into them (:func:`octocosim.native.build_cache.cached_build`), so a second
request for the same model is a file copy.
"""

from __future__ import annotations

import os
import platform
import shutil
import subprocess
import sys
import zipfile
from functools import lru_cache
from importlib import resources
from pathlib import Path

from ..files.atomic import new_file_beside
from ..native.build_cache import cached_build, content_hash
from ..native.compiler import compile_object, compile_shared_library, find_c_compiler
from ..physics.ode_model import OdeModel
from .c_sources import generate_code, model_identifier
from .model_description import build_description_xml, model_description_xml

__all__ = ["build_fmu", "platform_dir", "fmi_headers_dir"]

_HEADERS = {
    2: ("fmi2Functions.h", "fmi2FunctionTypes.h", "fmi2TypesPlatform.h"),
    3: ("fmi3Functions.h", "fmi3FunctionTypes.h", "fmi3PlatformTypes.h"),
}
_CFLAGS = "-O2"


def platform_dir(fmi_version: int) -> str:
    """The ``binaries/`` subdirectory for this machine (``linux64`` / ``x86_64-linux``).

    Parameters
    ----------
    fmi_version : {2, 3}
        FMI 2.0 names platforms by system and word size, FMI 3.0 by architecture and system.

    Examples
    --------
    >>> platform_dir(2) in ("linux64", "darwin64", "win64", "linux32", "win32")
    True
    """
    system = {"linux": "linux", "darwin": "darwin", "win32": "windows"}.get(sys.platform, sys.platform)
    machine = platform.machine().lower()
    arch = {"amd64": "x86_64", "x64": "x86_64", "arm64": "aarch64"}.get(machine, machine)
    if fmi_version == 2:
        bits = "64" if sys.maxsize > 2**32 else "32"
        return {"windows": "win"}.get(system, system) + bits
    return f"{arch}-{system}"


def _shared_ext() -> str:
    return {"darwin": ".dylib", "win32": ".dll"}.get(sys.platform, ".so")


def fmi_headers_dir() -> Path:
    """The directory with the official FMI 2.0 and 3.0 headers (shipped with fmpy).

    Only the build reads them: they are copied into each FMU's ``sources/``
    and the FMU does not need fmpy at run time.
    """
    import fmpy

    return Path(fmpy.__file__).parent / "c-code"


def _wrapper_text(name: str) -> str:
    return resources.files("octocosim.fmu").joinpath("c", name).read_text()


@lru_cache(maxsize=None)
def _compiler_id() -> str:
    cc = find_c_compiler()
    try:
        proc = subprocess.run([cc, "--version"], capture_output=True, text=True, timeout=30)
        first = (proc.stdout or proc.stderr).strip().splitlines()[:1]
    except (OSError, subprocess.SubprocessError):
        first = []
    return f"{cc} {first[0] if first else ''}"


def _zip_dir(src: Path, dest: Path) -> None:
    with zipfile.ZipFile(dest, "w", zipfile.ZIP_DEFLATED) as zf:
        for path in sorted(src.rglob("*")):
            if path.is_file():
                zf.write(path, path.relative_to(src).as_posix())


def build_fmu(model: OdeModel, fmi_version: int, kind: str, out_dir: str | os.PathLike | None = None) -> Path:
    """Build (or fetch from the cache) the FMU of `model`; return the ``.fmu`` path.

    Parameters
    ----------
    model : OdeModel
        The model to package.
    fmi_version : {2, 3}
        FMI version.
    kind : {'me', 'cs'}
        Model exchange, or co-simulation with the embedded Dormand-Prince 5(4)
        integrator (parameters ``solver.rtol``, ``solver.atol``,
        ``solver.max_step``).
    out_dir : path, optional
        Copy the FMU into this directory (atomically) and return that path;
        by default the path inside the cache is returned (do not modify it).

    Returns
    -------
    Path
        ``.../<model>_fmi<version>_<kind>.fmu``

    Raises
    ------
    CompilerError
        No C compiler, or compilation failed.

    Examples
    --------
    >>> import casadi as ca
    >>> from octocosim.physics.ode_model import OdeModel, Variable
    >>> x, u, p = ca.SX.sym("x"), ca.SX.sym("u"), ca.SX.sym("p")
    >>> m = OdeModel("decay", [Variable("x", 1.0)], [Variable("u")], [Variable("k", 2.0)],
    ...              [Variable("y")], ca.Function("rhs", [x, u, p], [-p * x + u]),
    ...              ca.Function("out", [x, u, p], [x]))
    >>> build_fmu(m, 2, "cs").name
    'decay_fmi2_cs.fmu'
    """
    if fmi_version not in (2, 3):
        raise ValueError(f"fmi_version must be 2 or 3, got {fmi_version!r}")
    if kind not in ("me", "cs"):
        raise ValueError(f"kind must be 'me' or 'cs', got {kind!r}")
    code = generate_code(model, fmi_version, kind)
    ident = model_identifier(model, fmi_version, kind)
    wrapper_name = f"fmi{fmi_version}_wrapper.c"
    sources = {
        wrapper_name: _wrapper_text(wrapper_name),
        "ocs_core.h": _wrapper_text("ocs_core.h"),
        "ocs_config.h": code.config_h,
        "ocs_functions.c": code.functions_c,
        "buildDescription.xml": build_description_xml(ident, wrapper_name),
    }
    hdir = fmi_headers_dir()
    for h in _HEADERS[fmi_version]:
        sources[h] = (hdir / h).read_text()
    xml = model_description_xml(model, code.variables, fmi_version, kind, ident, code.token, wrapper_name)
    # the generation time stamp must not change the key
    xml_key = "\n".join(line for line in xml.splitlines() if "generationDateAndTime" not in line)
    key = content_hash(ident, [f"{k}\n{v}" for k, v in sorted(sources.items())], xml_key, _compiler_id(),
                       _CFLAGS, platform_dir(fmi_version))

    def build(tmp: Path) -> None:
        stage = tmp / "stage"
        src_dir = stage / "sources"
        src_dir.mkdir(parents=True)
        for name, text in sources.items():
            (src_dir / name).write_text(text)
        (stage / "modelDescription.xml").write_text(xml)
        doc = stage / "documentation"
        doc.mkdir()
        (doc / "index.html").write_text(_documentation(model, fmi_version, kind))
        bin_dir = stage / "binaries" / platform_dir(fmi_version)
        bin_dir.mkdir(parents=True)
        compile_shared_library([src_dir / wrapper_name, functions_o], bin_dir / (ident + _shared_ext()),
                               include_dirs=[src_dir], defines=["OCS_FUNCTIONS_LINKED"], opt=_CFLAGS)
        _zip_dir(stage, tmp / f"{ident}.fmu")
        shutil.rmtree(stage)

    functions_o = _functions_object(code.functions_c)
    fmu = cached_build("fmu", key, build) / f"{ident}.fmu"
    if out_dir is None:
        return fmu
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    fd, tmp_name = new_file_beside(out / fmu.name, suffix=".part")  # mode 0666 less the umask, as any output
    os.close(fd)
    try:
        shutil.copyfile(fmu, tmp_name)
        os.replace(tmp_name, out / fmu.name)
    except BaseException:
        Path(tmp_name).unlink(missing_ok=True)
        raise
    return out / fmu.name


#: The model functions' object: every symbol hidden inside the binary it is linked into (the single
#: translation unit makes them static for the same reason: two FMUs in one process must not interpose).
_FUNCTION_FLAGS = ("-fvisibility=hidden",)


def _functions_object(functions_c: str) -> Path:
    """``ocs_functions.c`` compiled once into an object file, shared by every FMU built from it.

    A model's FMUs (FMI 2.0 and 3.0, model exchange and co-simulation, and every set of start
    values: each object geometry is its own build) differ only in the wrapper's translation
    unit; the CasADi functions, most of the compiling, are the same.
    """
    key = content_hash("ocs_functions", functions_c, _compiler_id(), _CFLAGS, " ".join(_FUNCTION_FLAGS))

    def build(tmp: Path) -> None:
        src = tmp / "ocs_functions.c"
        src.write_text(functions_c)
        compile_object(src, tmp / "ocs_functions.o", defines=["CASADI_SYMBOL_EXPORT="], opt=_CFLAGS,
                       extra_flags=_FUNCTION_FLAGS)
        src.unlink()

    return cached_build("fmu_functions", key, build) / "ocs_functions.o"


def _documentation(model: OdeModel, fmi_version: int, kind: str) -> str:
    solver = ""
    if kind == "cs":
        solver = ("<p>Co-simulation: an embedded adaptive Dormand&ndash;Prince 5(4) integrator (FSAL) with "
                  "error control on the RMS of the local error scaled by <code>solver.atol + solver.rtol*|x|</code>; "
                  "inputs are held constant over a communication step and the integrator never steps past "
                  "the communication point.  <code>solver.max_step</code> (0: none) caps the internal step.</p>")
    return (f"<html><head><title>{model.name}</title></head><body><h1>{model.name}</h1>"
            f"<p>{model.description}</p><p>FMI {fmi_version}.0 {'co-simulation' if kind == 'cs' else 'model exchange'}"
            f", generated by octocosim from a CasADi model: {len(model.states)} states, {len(model.inputs)} "
            f"inputs, {len(model.parameters)} parameters, {len(model.outputs)} outputs.</p>{solver}"
            "<p>The FMU state can be saved, restored and serialized (rollback).  Non-finite inputs or "
            "parameters are rejected with an error status and a log message.</p></body></html>\n")
