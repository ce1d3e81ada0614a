"""Folders that refuse writes, for the tests of unusable caches and outputs (issue 11)."""

from __future__ import annotations

import os
import shutil
import subprocess
from pathlib import Path


def read_only(folder: Path) -> None:
    """Create ``folder`` unwritable even for root (``chattr +i``), else by its mode bits."""
    folder.mkdir()
    if os.geteuid() == 0 and shutil.which("chattr"):
        subprocess.run(["chattr", "+i", str(folder)], check=True, capture_output=True)
    else:
        folder.chmod(0o555)


def writable_again(folder: Path) -> None:
    """Undo :func:`read_only` (so that pytest can remove its temporary folder)."""
    if folder.is_dir():
        if shutil.which("chattr"):
            subprocess.run(["chattr", "-i", str(folder)], capture_output=True)
        folder.chmod(0o755)
