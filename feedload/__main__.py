"""``python -m feedload`` and the ``feedload`` console script: the command-line interface."""

import atexit
import os
import sys
import threading

#: BLAS pools that numpy would start; feedload's linear algebra is on matrices of a few dozen
#: rows, where BLAS threads only fight feedload's own worker threads
BLAS_THREAD_VARIABLES = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")


def main():
    """Run the CLI with BLAS single-threaded unless the user says otherwise.

    The variables are read when numpy loads its BLAS, so they are set here, before the CLI
    imports numpy; a library user's interpreter is never touched (``import feedload`` sets
    nothing).
    """
    for variable in BLAS_THREAD_VARIABLES:
        os.environ.setdefault(variable, "1")
    from feedload.cli import main as cli
    cli(prog_name="feedload")


def run():
    """The ``feedload`` command and ``python -m feedload``: :func:`main`, then the quick
    exit (:func:`_exit`). A program that calls :func:`main` itself gets its SystemExit
    as usual."""
    try:
        main()
    except SystemExit as stop:
        _exit(stop)
        raise


def _exit(stop: SystemExit) -> None:
    """Exit with ``stop``'s code without the interpreter's teardown, when that is safe.

    Once numba is loaded, freeing every module's objects at exit takes 0.2 to 0.4 s, and
    it gives nothing back that the OS does not. So: the atexit handlers run, the streams
    are flushed, and the process ends. Only when no other thread is alive (a worker
    pool's threads are left to the normal exit, which joins them) and the code is a
    number; else this returns and the exit goes on as usual.
    """
    code = 0 if stop.code is None else stop.code
    if not isinstance(code, int) or threading.active_count() > 1:
        return
    atexit._run_exitfuncs()
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError):  # a closed pipe (| head): nothing more to say
            pass
    os._exit(code)


if __name__ == "__main__":
    run()
