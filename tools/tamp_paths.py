"""Where the tools find tamp's configs and the tamp executable, in the source tree and installed.

ROOT is the repository, or PREFIX/share/tamp once installed: the commands PREFIX/bin/tamp-NAME
are links to PREFIX/share/tamp/tools/NAME.py, and Python resolves the link, so this module and
ROOT/configs/ are found from the script's real place either way.
"""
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
