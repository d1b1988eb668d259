"""The ``feedload`` command group: one-line errors, exit codes, Ctrl-C, and the notice printed while numba compiles the kernels."""

from __future__ import annotations

import re
import sys

import click

from feedload import __version__

#: commands that keep their finished work and continue it with --resume
RESUMABLE = ("sweep", "study")
INTERRUPTED = 130   # exit status of a run stopped by Ctrl-C (128 + SIGINT)

#: printed once, on stderr, when numba compiles feedload's kernels (no warm cache)
COMPILE_NOTICE = "compiling kernels, once (about a minute) ..."


def _compile_notice_listener():
    """A numba event listener that prints COMPILE_NOTICE at the first compile of a feedload
    kernel: numba fires 'numba:compile' only on a real compile, never on a cache load."""
    import threading

    from numba.core import event

    class Notice(event.Listener):
        def __init__(self):
            self.lock = threading.Lock()
            self.shown = False

        def on_start(self, ev):
            dispatcher = (ev.data or {}).get("dispatcher")
            module = getattr(getattr(dispatcher, "py_func", None), "__module__", "") or ""
            if not module.startswith("feedload"):
                return
            with self.lock:
                if not self.shown:
                    self.shown = True
                    from feedload.cli.progress import notice
                    notice(COMPILE_NOTICE)

        def on_end(self, ev):
            pass

    return Notice()


_NOTICE = None   # the compile-notice listener, registered once per process


def _register_compile_notice(_module=None):
    global _NOTICE
    if _NOTICE is None:
        from numba.core import event
        _NOTICE = _compile_notice_listener()
        event.register("numba:compile", _NOTICE)


class _AfterImport:
    """A ``sys.meta_path`` finder that calls ``callback(module)`` once ``name`` is imported,
    so that a command that never needs numba (a cache hit) never imports it."""

    def __init__(self, name, callback):
        self.name, self.callback = name, callback

    def find_spec(self, fullname, path=None, target=None):
        if fullname != self.name:
            return None
        import importlib.machinery
        sys.meta_path.remove(self)
        spec = importlib.machinery.PathFinder.find_spec(fullname, path)
        if spec is None or spec.loader is None:
            return spec
        loader, callback = spec.loader, self.callback

        class Loader:
            def create_module(self, spec):
                return loader.create_module(spec)

            def exec_module(self, module):
                loader.exec_module(module)
                callback(module)

        spec.loader = Loader()
        return spec


def _compile_notice_when_numba_loads():
    """Register the compile notice now if numba is loaded, else as soon as it is."""
    if "numba" in sys.modules:
        _register_compile_notice()
    elif not any(isinstance(f, _AfterImport) for f in sys.meta_path):
        sys.meta_path.insert(0, _AfterImport("numba", _register_compile_notice))


class _Command(click.Command):
    """A command whose :class:`~feedload.errors.FeedloadError` or ``OSError`` becomes one
    ``Error:`` line and its exit code (2: with the command's usage), not a traceback."""

    def invoke(self, ctx):
        from feedload.errors import FeedloadError, os_reason
        try:
            return super().invoke(ctx)
        except KeyboardInterrupt:
            # as Abort, which click passes on untouched: for KeyboardInterrupt it would
            # write a blank line to stderr first, which is not a JSON line (--log-json)
            raise click.Abort() from None
        except FeedloadError as err:
            if err.exit_code == 2:
                raise click.UsageError(str(err), ctx=ctx) from None
            raise Failure(str(err), err.exit_code) from None
        except OSError as err:
            where = f"{err.filename}: " if getattr(err, "filename", None) else ""
            raise Failure(f"{where}{os_reason(err)}", 1) from None


class Failure(click.ClickException):
    """One ``Error:`` line and an exit code other than click's usage code 2."""

    def __init__(self, message, exit_code=1):
        super().__init__(message)
        self.exit_code = exit_code



class FeedloadGroup(click.Group):
    """click group whose errors are one line and whose Ctrl-C exits 130; every command is a
    :class:`_Command`."""

    command_class = _Command

    def main(self, args=None, prog_name=None, complete_var=None, standalone_mode=True, **extra):
        if not standalone_mode:
            return super().main(args, prog_name, complete_var, standalone_mode, **extra)
        argv = list(sys.argv[1:] if args is None else args)
        command = next((a for a in argv if a in self.commands), None)
        from feedload.cli import progress
        progress.forget_json_log()
        try:
            code = super().main(argv, prog_name or "feedload", complete_var,
                                standalone_mode=False, **extra)
        except click.ClickException as err:
            if type(err).__name__ == "NoArgsIsHelpError":   # bare `feedload`: the help
                click.echo(err.format_message())
                sys.exit(err.exit_code)
            message = re.sub(r"\s*\n\s*", " ", err.format_message().strip())  # one line
            click.echo(f"Error: {message}", err=True)
            sys.exit(err.exit_code)
        except (click.Abort, KeyboardInterrupt):
            hint = ("; run the same command with --resume to continue (finished work is kept)"
                    if command in RESUMABLE else "")
            message = f"feedload {command or ''}: interrupted{hint}".replace(" :", ":")
            # with --log-json the last line says so as JSON (stderr holds JSON lines only)
            if not progress.interrupted(message):
                click.echo(f"\n{message}", err=True)
            sys.exit(INTERRUPTED)
        sys.exit(code if isinstance(code, int) else 0)


@click.group(cls=FeedloadGroup, context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(__version__, prog_name="feedload")
def main():
    """Equilibrium attitude of a gun mount's flexible feed guides and the feed load."""
    _compile_notice_when_numba_loads()
