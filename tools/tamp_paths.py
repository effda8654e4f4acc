"""Where the tools find tamp's configs and the tamp executable, in the source tree and installed,
how they open a result file, and how they write an output file whole.

ROOT is the repository, or PREFIX/share/tamp once installed: the commands PREFIX/bin/tamp-NAME
are links to PREFIX/share/tamp/tools/NAME.py, and Python resolves the link, so this module and
ROOT/configs/ are found from the script's real place either way.
"""
import os
import pathlib
import shutil
import sys

ROOT = pathlib.Path(__file__).resolve().parent.parent
CONFIGS = ROOT / "configs"
TAMP_HELP = "default: the tamp beside this command, else build/tamp"


def default_tamp():
    """The tamp beside the running command (installed: PREFIX/bin/tamp), else the source tree's
    build/tamp, else the one on PATH."""
    for candidate in (pathlib.Path(sys.argv[0]).parent / "tamp", ROOT / "build" / "tamp"):
        if candidate.is_file():
            return str(candidate)
    return "tamp"


def tamp_command(tamp, tool):
    """`tamp` as given to --tamp if it runs, else a one-line error naming it and exit 1."""
    found = shutil.which(tamp)
    if found is None:
        print(f"{tool}: --tamp {tamp}: no such executable", file=sys.stderr)
        sys.exit(1)
    return found


def write_atomically(path, mode, fill, fail):
    """fill(f) writes path ("w" text or "wb" binary) through a temporary beside it, renamed at
    the end; on an error (a full disk) the temporary goes and fail(message) is called: no
    partial file is left."""
    tmp = f"{path}.tmp{os.getpid()}"
    try:
        with open(tmp, mode, **({"newline": ""} if "b" not in mode else {})) as f:
            fill(f)
        os.replace(tmp, path)
    except OSError as e:
        if os.path.exists(tmp):
            os.remove(tmp)
        fail(f"{path}: cannot write: {e.strerror}")


def open_result(path, need, fail):
    """path opened with h5py, once it exists, is HDF5 and has every dataset in need; else
    fail(message) with the first of those that does not hold."""
    import h5py

    if not os.path.isfile(path):
        fail(f"{path}: no such file")
    try:
        f = h5py.File(path, "r")
    except OSError:
        fail(f"{path}: not an HDF5 file")
    missing = [k for k in need if k not in f]
    if missing:
        f.close()
        fail(f"{path}: not a tamp result (no /{missing[0]})")
    return f
