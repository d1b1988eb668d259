"""``python -m feedload``: the command-line interface, without a console script on PATH."""

from .cli import main

if __name__ == "__main__":
    main(prog_name="feedload")
