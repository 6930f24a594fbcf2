"""Progress: a tqdm bar on a terminal only; plain lines (no carriage returns) in a log file."""
from __future__ import annotations

import io

from cosim.progress import LineProgress, progress_bar


class _Terminal(io.StringIO):
    def isatty(self):
        return True


def test_off_a_terminal_progress_is_ten_plain_lines():
    log = io.StringIO()  # isatty() is False, as for a file or a pipe
    bar = progress_bar(1000, "step", stream=log)
    assert isinstance(bar, LineProgress)
    for n in range(0, 1001, 50):
        bar.set_postfix_str(f"t={n * 1e-4:.3f} s")
        bar.update(n - bar.n)
    bar.close()
    lines = log.getvalue().splitlines()
    assert "\r" not in log.getvalue() and len(lines) == 10  # one per tenth
    assert lines[0] == "cosim: 10 % (100 of 1000 steps), t = 0.010 s"
    assert lines[-1] == "cosim: 100 % (1000 of 1000 steps), t = 0.100 s"


def test_on_a_terminal_progress_is_a_tqdm_bar():
    from tqdm import tqdm

    term = _Terminal()
    bar = progress_bar(10, "step", stream=term, mininterval=0)
    assert isinstance(bar, tqdm)
    bar.update(10)
    bar.close()
    assert "\r" in term.getvalue() and "10/10" in term.getvalue()


def test_a_run_into_a_log_file_writes_no_bar(tmp_path, capfd):
    """`cosim run` with stderr captured (not a tty): progress lines, no tqdm redraws."""
    from cosim.cli import main

    assert main(["run", "--set", "simulation.distance=1.0", "--set", "output.plots=false",
                 "-o", str(tmp_path)]) == 0
    err = capfd.readouterr().err
    assert "\r" not in err and "it/s" not in err
    assert "cosim: 100 % (" in err and "steps), t = " in err
