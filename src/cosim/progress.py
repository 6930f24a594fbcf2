"""Progress of a long job: a tqdm bar on a terminal or in a notebook, plain lines otherwise.

A bar redrawn with carriage returns is noise in a log file or a CI transcript, so off a
terminal (stderr not a tty, no notebook kernel) the job writes one line per tenth of its work
instead: `cosim: 40 % (8000 of 20000 steps), t = 0.800 s, RTF 0.27`.
"""
from __future__ import annotations

import sys


def in_notebook() -> bool:
    """True inside a Jupyter kernel (where tqdm.auto draws a widget)."""
    shell = sys.modules.get("IPython")
    try:
        return shell is not None and "IPKernelApp" in shell.get_ipython().config
    except AttributeError:  # IPython imported, no interactive shell
        return False


def progress_bar(total: int, unit: str, *, stream=None, mininterval: float = 0.5):
    """A tqdm bar on a terminal or in a notebook; else a `LineProgress` writing to `stream`
    (stderr). Both have update(n), set_postfix_str(s), close() and the attribute n."""
    stream = sys.stderr if stream is None else stream
    if in_notebook():
        from tqdm.auto import tqdm

        return tqdm(total=total, unit=unit, dynamic_ncols=True, mininterval=mininterval)
    if stream.isatty():
        from tqdm import tqdm

        return tqdm(total=total, unit=unit, dynamic_ncols=True, mininterval=mininterval, file=stream)
    return LineProgress(total, unit, stream)


class LineProgress:
    """tqdm's interface as plain log lines: one at every further tenth of `total`."""

    def __init__(self, total: int, unit: str, stream, parts: int = 10):
        self.total, self.unit, self.stream, self.parts = total, unit, stream, parts
        self.n, self._postfix, self._reported = 0, "", 0

    def update(self, k: int = 1) -> None:
        self.n += k
        part = self.parts * self.n // self.total if self.total > 0 else self.parts
        if part > self._reported:
            self._reported = part
            extra = f", {self._postfix}" if self._postfix else ""
            print(f"cosim: {100 * self.n // max(self.total, 1)} % ({self.n} of {self.total} "
                  f"{self.unit}s){extra}", file=self.stream, flush=True)

    def set_postfix_str(self, s: str, refresh: bool = True) -> None:
        self._postfix = s.replace("=", " = ")

    def close(self) -> None:
        pass
