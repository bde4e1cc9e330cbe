"""`cenav-cli adapt`: user errors are one-line messages with exit status 2."""

import subprocess
import sys
from pathlib import Path

import pytest

CLI = str(Path(sys.executable).with_name("cenav-cli"))


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (["--variant", "bogus", "--iterations", "1"], "unknown variant"),
        (["--variant", "pure-rl"], "exactly one training budget"),
        # no --expert takes the shipped ge-velflow, as `submit adapt` does; a wrong kind is refused
        (["--variant", "cenav", "--expert", "ge-regression", "--iterations", "3"], "needs a velflow expert"),
    ],
)
def test_adapt_rejects_bad_input_with_one_line_error(args, needle, tmp_path):
    proc = subprocess.run([CLI, "adapt", "--out", str(tmp_path), *args], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error:") and needle in lines[0]
    assert not (tmp_path / "checkpoints").exists()
