"""``python -m feedload`` and the ``feedload`` console script: the command-line interface."""

import os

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


if __name__ == "__main__":
    main()
