"""What delta-pin tells a person while it works: notes, and progress as a bar or as plain lines.

Everything goes to stderr, so stdout keeps only results. Progress is a tqdm bar when stderr
is a terminal; in a log file (a pipe, a batch job's output) it is a few plain lines, one
at each quarter, never a bar redrawn with carriage returns.
"""

from __future__ import annotations

import sys
import time

#: Plain-line progress reports at these fractions of the work.
LOG_FRACTIONS = (0.25, 0.5, 0.75, 1.0)

_said: set[str] = set()


def note(message: str, once: bool = True) -> None:
    """Print ``delta-pin: message`` on stderr (once per process for the same message)."""
    if once and message in _said:
        return
    _said.add(message)
    print(f"delta-pin: {message}", file=sys.stderr, flush=True)


def interactive() -> bool:
    """True when stderr is a terminal (a person watching), False in a log."""
    try:
        return sys.stderr.isatty()
    except (AttributeError, ValueError):
        return False


def _seconds(value: float) -> str:
    return f"{value:.1f} s" if value < 10 else f"{value:.0f} s"


class Progress:
    """Progress of ``total`` items of work named ``label``.

    ``advance(n, failed=...)`` reports finished items. With ``enabled`` False nothing is
    shown; in a log, a line is printed as the work passes each of ``fractions``.
    ``close()`` ends the bar (it is also a context manager).
    """

    def __init__(self, label: str, total: int, enabled: bool = True, unit: str = "it",
                 fractions: tuple[float, ...] = LOG_FRACTIONS) -> None:
        self.label, self.total, self.done, self.failed = label, int(total), 0, 0
        self.fractions = fractions
        self.enabled = enabled and total > 0
        self._start = time.perf_counter()
        self._bar = None
        self._next = 0
        if self.enabled and interactive():
            from tqdm import tqdm

            self._bar = tqdm(total=self.total, desc=label, unit=unit, file=sys.stderr,
                             leave=True, dynamic_ncols=True)

    def __enter__(self) -> Progress:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def advance(self, n: int = 1, failed: bool = False) -> None:
        """Record ``n`` more finished items (``failed``: one of them stopped early)."""
        self.done += n
        self.failed += int(failed)
        if not self.enabled:
            return
        if self._bar is not None:
            if failed:
                self._bar.set_postfix_str(f"{self.failed} stopped early (recorded)")
            self._bar.update(n)
            return
        while self._next < len(self.fractions) and \
                self.done >= self.fractions[self._next] * self.total:
            self._next += 1
            elapsed = time.perf_counter() - self._start
            left = elapsed / max(self.done, 1) * (self.total - self.done)
            extra = f", {self.failed} stopped early" if self.failed else ""
            rest = f", about {_seconds(left)} left" if self.done < self.total else ""
            print(f"{self.label}: {self.done}/{self.total} done in {_seconds(elapsed)}"
                  f"{rest}{extra}", file=sys.stderr, flush=True)

    def update(self, done: int) -> None:
        """Set the number of finished items to ``done``."""
        if done > self.done:
            self.advance(done - self.done)

    def close(self) -> None:
        """End the bar."""
        if self._bar is not None:
            self._bar.close()
            self._bar = None


def run_showing_elapsed(cmd: list[str], label: str, enabled: bool = True,
                        every: float = 10.0):
    """``subprocess.run(cmd, capture_output=True, text=True)``, saying how long it has run.

    For a child that prints nothing for minutes (a compiler): on a terminal one line
    redrawn every ``every`` seconds, in a log a plain line every three times that.
    """
    import subprocess

    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    start, shown = time.perf_counter(), False
    terminal = interactive()
    period = every if terminal else 3 * every
    while True:
        try:
            out, err = proc.communicate(timeout=period)
            break
        except subprocess.TimeoutExpired:
            if enabled:
                elapsed = _seconds(time.perf_counter() - start)
                end = "\r" if terminal else "\n"
                print(f"delta-pin: {label}: {elapsed} elapsed", end=end, file=sys.stderr,
                      flush=True)
                shown = True
        except BaseException:  # Ctrl-C or a signal: the child goes too
            proc.kill()
            proc.wait()
            raise
    if shown and terminal:
        print(file=sys.stderr, flush=True)  # past the redrawn line
    return subprocess.CompletedProcess(cmd, proc.returncode, out, err)

