"""Choose a libLLVM that drjit's LLVM backend can use, before drjit loads one.

drjit loads the system's libLLVM when an ``llvm_*`` variant is set. Measured on
Debian 12 with drjit 1.5: LLVM 14, 15 and 16 abort the process in the middle of
a render (``LLVM ERROR: Cannot select: ...``), LLVM 19 works, and the LLVM 23 of
the ``karellen-llvm-core`` wheel is refused ("LLVM API initialization
failed"). This module picks the newest library from 19 up to 22 (17, 18 and
20-22 were not available to test) and points ``DRJIT_LIBLLVM_PATH`` at it. A
path the user set is honoured unless its version is one known to fail. Where
its search finds none (macOS, conda and other layouts it does not know), drjit
searches itself, and :func:`check_loaded` refuses what it loaded if that is a
version known to fail.

``mitsuba-phong llvm`` prints the choice (exit status 1 and the install command
when this module's search finds none).
"""

from __future__ import annotations

import glob
import os
import re

#: Oldest major version that renders (16 and older abort in instruction selection).
OLDEST_WORKING = 17
#: Oldest major version picked automatically (the one verified here).
OLDEST_VERIFIED = 19
#: Newest major version drjit 1.5 accepts (23 was refused at initialization).
NEWEST_VERSION = 22
#: The Debian package that provides a working library (Debian 12 and 13).
DEBIAN_PACKAGE = "libllvm19"

SEARCH_DIRS = (
    "/usr/lib/x86_64-linux-gnu",
    "/usr/lib/aarch64-linux-gnu",
    "/usr/lib64",
    "/usr/lib",
    "/usr/local/lib",
    *sorted(glob.glob("/usr/lib/llvm-*/lib"), reverse=True),
)

_NAME = re.compile(r"^libLLVM(?:-(\d+)(?:\.[\d.]*)?\.so(?:\.[\d.]+)?|\.so\.(\d+)(?:\.[\d.]+)?)$")


class LLVMError(RuntimeError):
    """No libLLVM that drjit can use (the message says what to install)."""


def major_version(path: str) -> int | None:
    """The LLVM major version in a library's file name (``libLLVM-19.so``,
    ``libLLVM.so.19.1``), read from the file a symbolic link points to first;
    None when no name carries a plausible one (LLVM 4 or later)."""
    for name in (os.path.basename(os.path.realpath(path)), os.path.basename(path)):
        match = _NAME.match(name)
        if match and int(match.group(1) or match.group(2)) >= 4:
            return int(match.group(1) or match.group(2))
    return None


def is_known_broken(version: int | None) -> bool:
    return version is not None and not OLDEST_WORKING <= version <= NEWEST_VERSION


def candidates(search_dirs=SEARCH_DIRS) -> list[tuple[int, str]]:
    """Every libLLVM found in ``search_dirs`` as (major version, path)."""
    found = {}
    for folder in search_dirs:
        for path in glob.glob(os.path.join(folder, "libLLVM*.so*")):
            version = major_version(path)
            if version is not None and os.path.isfile(path):
                found.setdefault(version, path)
    return sorted(found.items())


def install_hint() -> str:
    return (f"install LLVM 19 with 'apt-get install {DEBIAN_PACKAGE}' (Debian 12/13; "
            f"prefix sudo when not root), or set DRJIT_LIBLLVM_PATH to a libLLVM "
            f"{OLDEST_WORKING}..{NEWEST_VERSION}")


def find_libllvm(search_dirs=SEARCH_DIRS) -> str:
    """Path of the newest supported libLLVM in ``search_dirs``; raises
    :class:`LLVMError` naming what was found and what to install."""
    found = candidates(search_dirs)
    usable = [path for version, path in found if OLDEST_VERIFIED <= version <= NEWEST_VERSION]
    if usable:
        return usable[-1]
    seen = ", ".join(f"{v} ({p})" for v, p in found) or "none"
    raise LLVMError(f"mitsuba_phong: no libLLVM that drjit can use was found (found: {seen}; "
                    f"LLVM <= {OLDEST_WORKING - 1} aborts renders, > {NEWEST_VERSION} is "
                    f"refused); {install_hint()}")


#: A function of LLVM's C API that every libLLVM drjit can use exports.
LLVM_SYMBOL = "LLVMContextCreate"


def not_libllvm(path: str) -> str | None:
    """Why the library at ``path`` is not a libLLVM, or None: it does not
    load as a shared library (not an ELF file, another machine's, missing
    dependencies: the loader's reason), or it does not export LLVM's C API
    (:data:`LLVM_SYMBOL`: libc, another library). Loaded with ctypes, lazily
    and locally, without drjit: drjit would load it the same way."""
    import ctypes

    try:
        library = ctypes.CDLL(path, mode=os.RTLD_LAZY | os.RTLD_LOCAL)
    except OSError as error:
        return f"is not a shared library that loads ({' '.join(str(error).split())})"
    if not hasattr(library, LLVM_SYMBOL):
        return f"is not a libLLVM (it does not export LLVM's C API: {LLVM_SYMBOL})"
    return None


def configure(search_dirs=SEARCH_DIRS) -> str | None:
    """Point ``DRJIT_LIBLLVM_PATH`` at a supported libLLVM unless the user set it,
    and return the path in force; None when ``search_dirs`` hold no supported
    one (drjit then searches itself). Raises :class:`LLVMError` when the
    user's library is missing, of a version known to crash, or no libLLVM
    (:func:`not_libllvm`)."""
    user_path = os.environ.get("DRJIT_LIBLLVM_PATH")
    if user_path:
        if not os.path.isfile(user_path):
            raise LLVMError(f"mitsuba_phong: DRJIT_LIBLLVM_PATH={user_path} does not exist; "
                            f"{install_hint()}")
        version = major_version(user_path)
        if is_known_broken(version):
            raise LLVMError(f"mitsuba_phong: DRJIT_LIBLLVM_PATH={user_path} is LLVM {version}, "
                            f"which drjit cannot use (LLVM <= {OLDEST_WORKING - 1} aborts "
                            f"renders, > {NEWEST_VERSION} is refused); {install_hint()}")
        reason = not_libllvm(user_path)
        if reason:
            raise LLVMError(f"mitsuba_phong: DRJIT_LIBLLVM_PATH={user_path} {reason}; {install_hint()}")
        return user_path
    try:
        path = find_libllvm(search_dirs)
    except LLVMError:
        return None
    os.environ["DRJIT_LIBLLVM_PATH"] = path
    return path


def loaded_libraries() -> set[str]:
    """Real paths of the libLLVM libraries mapped into this process (Linux)."""
    try:
        with open("/proc/self/maps") as maps:
            return {os.path.realpath(line.split()[-1]) for line in maps if "libLLVM" in line}
    except OSError:
        return set()


def check_loaded() -> None:
    """Raise :class:`LLVMError` when drjit seems to run on a broken libLLVM: the
    configured library is not mapped but one of a version known to fail is
    (the variant was set before ``import mitsuba_phong`` could choose), or,
    with none configured (drjit searched itself), every one mapped is of such
    a version. Another library's LLVM beside drjit's (Mesa's llvmpipe links
    LLVM 15) is fine."""
    loaded = loaded_libraries()
    configured = os.environ.get("DRJIT_LIBLLVM_PATH")
    if configured and os.path.realpath(configured) in loaded:
        return
    broken = sorted(p for p in loaded if is_known_broken(major_version(p)))
    if broken and (configured or len(broken) == len(loaded)):
        advice = "import mitsuba_phong before setting the variant, or " if configured else ""
        raise LLVMError(f"mitsuba_phong: drjit loaded {broken[0]} (LLVM "
                        f"{major_version(broken[0])}), which aborts renders; "
                        f"{advice}{install_hint()}")


# ---------------------------------------------------------------- instruction-set target

#: Instruction sets drjit's LLVM backend can be told to generate instead of the
#: host's own, by $MITSUBA_PHONG_LLVM_TARGET: float32 results of intersections
#: and of drjit's reciprocal/rsqrt approximations differ between them, so the
#: test suite runs its hard cases under each (name -> LLVM cpu, features,
#: vector width, the /proc/cpuinfo flag the host needs).
TARGETS = {
    "avx2": ("haswell", "+avx2,+fma,+avx,+sse4.2,-avx512f", 8, "avx2"),
}


def _core_library():
    import ctypes

    import drjit

    return ctypes.CDLL(os.path.join(os.path.dirname(drjit.__file__), "libdrjit-core.so"))


def host_flags() -> set[str]:
    """The CPU flags of this machine (Linux; empty elsewhere)."""
    try:
        with open("/proc/cpuinfo") as cpuinfo:
            for line in cpuinfo:
                if line.startswith("flags"):
                    return set(line.split(":", 1)[1].split())
    except OSError:
        pass
    return set()


def target() -> tuple[str, str, int]:
    """(cpu, features, vector width) drjit's LLVM backend generates code for."""
    import ctypes

    core = _core_library()
    cpu, features = core._Z19jit_llvm_target_cpuv, core._Z24jit_llvm_target_featuresv
    cpu.restype = features.restype = ctypes.c_char_p
    width = core._Z21jit_llvm_vector_widthv
    width.restype = ctypes.c_uint32
    return cpu().decode(), features().decode(), int(width())


def set_target(name: str) -> None:
    """Make drjit generate code for the instruction set ``name`` (a key of
    :data:`TARGETS`) instead of the host's. Call after an llvm variant is set
    and before the first kernel runs; kernels cached for other targets are not
    reused (the target is part of the kernel's IR). Raises :class:`LLVMError`
    for an unknown name, or one this CPU cannot run (asking for instructions
    the CPU lacks would crash the process)."""
    import ctypes

    if name not in TARGETS:
        raise LLVMError(f"mitsuba_phong: MITSUBA_PHONG_LLVM_TARGET must be one of "
                        f"{', '.join(TARGETS)}, got '{name}'")
    cpu, features, width, flag = TARGETS[name]
    if flag not in host_flags():
        raise LLVMError(f"mitsuba_phong: MITSUBA_PHONG_LLVM_TARGET={name} needs a CPU with "
                        f"'{flag}', which this one lacks")
    set_target_fn = _core_library()._Z19jit_llvm_set_targetPKcS0_j
    set_target_fn.argtypes = [ctypes.c_char_p, ctypes.c_char_p, ctypes.c_uint32]
    set_target_fn.restype = None
    set_target_fn(cpu.encode(), features.encode(), width)
