import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SCRIPTS = ROOT / "scripts"


@pytest.fixture
def run_script(tmp_path):
    """Run a script as a user would: a fresh interpreter, returning (rc, stdout, stderr)."""
    import subprocess

    def run(name, *args, cwd=None):
        proc = subprocess.run([sys.executable, str(SCRIPTS / name), *map(str, args)],
                              capture_output=True, text=True, cwd=cwd or tmp_path, timeout=600)
        return proc.returncode, proc.stdout, proc.stderr

    return run
