"""`qcdos reproduce` shows a tqdm bar on a terminal and stays quiet in a pipe."""

import fcntl
import os
import re
import pty
import struct
import subprocess
import sys
import termios


def _run_on_pty(args):
    master, slave = pty.openpty()
    fcntl.ioctl(slave, termios.TIOCSWINSZ, struct.pack("HHHH", 24, 100, 0, 0))  # a real 100-column terminal
    proc = subprocess.run(args, stdout=slave, stderr=slave, check=False)
    os.close(slave)
    out = b""
    try:
        while chunk := os.read(master, 65536):
            out += chunk
    except OSError:  # EIO once the child's side is closed
        pass
    os.close(master)
    return proc.returncode, out.decode("utf-8", "replace")


def test_progress_bar_on_terminal_only(tmp_path):
    cmd = [sys.executable, "-m", "qcdos", "reproduce", "general", "--out"]
    code, tty_out = _run_on_pty(cmd + [str(tmp_path / "tty")])
    assert code == 0
    # the bar was drawn and completed: "100%|████| n/n [..."
    assert re.search(r"100%\|[^|\n]*\| (\d+)/\1 \[", tty_out), tty_out
    piped = subprocess.run(cmd + [str(tmp_path / "pipe")], capture_output=True, text=True, check=True)
    assert "%|" not in piped.stderr and "%|" not in piped.stdout
    assert "Consensus reached" in piped.stdout
