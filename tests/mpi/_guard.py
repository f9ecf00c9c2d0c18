"""The ending of every MPI check script: a hung rank ends the run after a time limit, and an
exception on one rank aborts all of them (the others would wait in a collective call)."""

import faulthandler
import sys
import traceback

from mpi4py import MPI


def run_checked(main, limit=240):
    """``sys.exit(main())`` with a traceback dump after ``limit`` seconds and MPI_Abort on
    an exception."""
    faulthandler.dump_traceback_later(limit, exit=True)
    try:
        sys.exit(main())
    except Exception:
        traceback.print_exc()
        MPI.COMM_WORLD.Abort(1)
