"""What a long command shows while it runs: one overall tqdm bar, or JSON lines.

The solver reports ``(stage, done, total)`` for each batch of independent work items as
they finish (:func:`feedload.solver.equilibrium.solve_branches`); how many batches follow is only
known as they are announced. :class:`Progress` adds every announced batch to one overall
total, and estimates the parts of the run not yet started (the other guide, say) from the
parts already seen, so that a run has one bar from 0 to 100 % with a rate and an ETA, its
label naming the stage that is running.

With ``log_json`` the same events go to stderr as JSON lines instead, one object per
line: ``{"event": "progress", "command", "stage", "done", "total", "elapsed_s"}`` (at most
every ``JSON_INTERVAL_S`` and at each stage change), ``{"event": "wrote", "path"}`` per
file written and ``{"event": "result", ...}`` with the run's summary at the end. A run
stopped by Ctrl-C ends with ``{"event": "interrupted", "command", "message", "stage",
"done", "elapsed_s"}`` instead, and a part stopped by Ctrl-C or an error writes no
``"stage": "done"`` line (a monitor must not record the run as finished). A notice
from outside the command's own flow (numba's first compile, :func:`notice`) is then a
``{"event": "notice", "message"}`` line, so that stderr holds JSON lines only.
"""

from __future__ import annotations

import json
import sys
import time

from feedload.text import jsonable

#: shortest time between two JSON progress lines of the same stage [s]
JSON_INTERVAL_S = 0.5

#: the open Progress of this process that logs JSON lines, if any (see :func:`notice`)
_json_log = None


def notice(message):
    """Tell the user ``message`` on stderr: as a JSON ``notice`` line while a command logs
    JSON lines, else as the plain line."""
    log = _json_log
    if log is not None and not log._closed:
        log.event("notice", message=message)
    else:
        sys.stderr.write(message + "\n")
        sys.stderr.flush()


def interrupted(message) -> bool:
    """Say on this command's JSON lines, if it writes any, that Ctrl-C stopped it, with
    ``message``; False when it writes none (the caller prints ``message`` instead)."""
    if _json_log is None:
        return False
    _json_log.interrupted(message)
    return True


def forget_json_log():
    """A new command starts: the JSON lines of an earlier one (in this process) are not
    its own."""
    global _json_log
    _json_log = None


class Progress:
    """One overall progress display for a command run.

    Parameters
    ----------
    command : str  Command name, shown in the label and in every JSON line
    parts : int  Parts the run is made of (guides, pictures ...); the work of the parts
        not yet started is estimated from those seen
    quiet : bool  Show nothing (JSON lines still go out with ``log_json``)
    log_json : bool  JSON lines on stderr instead of a bar
    stream : file or None  Where to write (default: ``sys.stderr``); a bar is drawn only
        when it is a terminal
    """

    def __init__(self, command, parts=1, quiet=False, log_json=False, stream=None):
        self.command = command
        self.stream = stream if stream is not None else sys.stderr
        self.log_json = log_json
        is_tty = getattr(self.stream, "isatty", lambda: False)()
        self.draw = not log_json and not quiet and is_tty
        self.parts = max(1, int(parts))
        self.part_work = []          # work items of each finished part
        self.part_first = []         # size of each finished part's first batch
        self.part = None             # label of the part running now
        self.current = 0             # work items announced in the running part
        self.first = 0               # size of the running part's first batch
        self.done = 0
        self.stage = ""
        self.start = time.monotonic()
        self._last_json = 0.0
        self._bar = None
        self._closed = False
        if log_json:
            global _json_log
            _json_log = self

    # -------------------------------------------------------------- estimates

    def total(self) -> int:
        """Work items announced so far plus an estimate for the rest.

        A running part is estimated from its first batch and the ratio of work to first
        batch of the finished parts (at least what it announced); a part not yet started
        as the mean finished part (or, before any finished, as the running one).
        """
        current = self.current
        ratios = [work / first for work, first in zip(self.part_work, self.part_first)
                  if first]
        if ratios and self.first:
            current = max(current, self.first * sum(ratios) / len(ratios))
        started = len(self.part_work) + (1 if self.part is not None or self.current else 0)
        left = max(0, self.parts - started)
        seen = self.part_work or ([current] if current else [])
        per_part = sum(seen) / len(seen) if seen else 0
        return max(self.done, round(sum(self.part_work) + current + left * per_part))

    # -------------------------------------------------------------- events

    def begin(self, part):
        """Start the next part of the run (its label prefix, e.g. 'lower guide')."""
        if self.part is not None:
            self.part_work.append(self.current)
            self.part_first.append(self.first)
        self.part, self.current, self.first = part, 0, 0

    def batch(self, stage, done, total, part=None):
        """A solver callback: item ``done`` of a batch of ``total`` finished in ``stage``."""
        if part is not None and part != self.part:
            self.begin(part)
        if done == 1:     # the solver counts each batch from 1: a new batch is announced
            self.current += total
            self.first = self.first or total
        self.done += 1
        self._update(f"{self.part}: {stage}" if self.part else stage)

    def solver(self, part=None):
        """``progress(stage, done, total)`` for :func:`solve_branches` of one part."""
        return lambda stage, done, total: self.batch(stage, done, total, part=part)

    def sweep(self):
        """``progress(guide, stage, done, total)`` for :func:`feedload.workflows.sweep.run_sweep`."""
        return lambda guide, stage, done, total: self.batch(stage, done, total,
                                                            part=f"{guide} guide")

    def step(self, stage, done, total, part=None):
        """A counted part: ``done`` of ``total`` items of ``stage`` (pictures, variants)."""
        if part is not None and part != self.part:
            self.begin(part)
        self.current = max(self.current, total)
        self.done += 1
        self._update(stage)

    def _update(self, stage):
        changed = stage != self.stage
        self.stage = stage
        if self.log_json:
            now = time.monotonic()
            if changed or now - self._last_json >= JSON_INTERVAL_S:
                self._last_json = now
                self.event("progress", stage=stage, done=self.done, total=self.total(),
                           elapsed_s=round(now - self.start, 3))
        elif self.draw:
            if self._bar is None:
                from tqdm import tqdm
                self._bar = tqdm(total=self.total(), file=self.stream, dynamic_ncols=True,
                                 unit="task", leave=False, mininterval=0.2,
                                 desc=f"{self.command} {stage}")
            self._bar.total = self.total()
            if changed:
                self._bar.set_description_str(f"{self.command} {stage}", refresh=False)
            self._bar.update(1)

    def event(self, kind, **fields):
        """Write one JSON line (only with ``log_json``)."""
        if self.log_json:
            record = {"event": kind, "command": self.command, **jsonable(fields)}
            self.stream.write(json.dumps(record) + "\n")
            self.stream.flush()

    def wrote(self, path):
        self.event("wrote", path=str(path))

    def result(self, summary):
        self.event("result", **summary)

    def echo(self, line):
        """A line of text that must not break the bar."""
        if self._bar is not None:
            self._bar.write(line, file=sys.stdout)
        else:
            print(line, flush=True)

    def interrupted(self, message):
        """With JSON lines, the ``interrupted`` line: ``message`` and where the run was
        when Ctrl-C came."""
        self.event("interrupted", message=message, stage=self.stage, done=self.done,
                   elapsed_s=round(time.monotonic() - self.start, 3))

    def close(self, stopped=None):
        """End the display; with JSON lines, a last progress line with the actual total,
        unless the run was ``stopped`` by an exception (Ctrl-C, an error): it did not
        finish, and the command group says why (:func:`interrupted`, an ``Error:`` line)."""
        if self.log_json and self.done and not self._closed and stopped is None:
            self.event("progress", stage="done", done=self.done, total=self.done,
                       elapsed_s=round(time.monotonic() - self.start, 3))
        self._closed = True
        if self._bar is not None:
            self._bar.close()
            self._bar = None

    def __enter__(self):
        return self

    def __exit__(self, exc_type, exc, traceback):
        self.close(stopped=exc)
