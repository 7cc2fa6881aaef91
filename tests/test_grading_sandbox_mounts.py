"""The sandbox's mount order: bwrap applies mounts in order, so the empty /tmp must come
before every bind, or it hides a venv, checkout or data folder that lives under /tmp (a CI
clone there once made every sandboxed kernel die before kernel_info)."""
from __future__ import annotations

from pathlib import Path

from vrmath.grading.sandbox import SandboxKernelManager


def test_tmpfs_tmp_comes_before_every_bind(tmp_path: Path):
    km = SandboxKernelManager(data_dir=str(tmp_path))
    km._sandbox_dir = tmp_path / "k"
    args = km._bwrap([str(Path("/usr/bin/python3")), "-m", "ipykernel_launcher"], str(tmp_path / "cwd"))
    tmp_at = [i for i in range(len(args) - 1) if args[i] == "--tmpfs" and args[i + 1] == "/tmp"]
    assert len(tmp_at) == 1
    binds = [i for i, a in enumerate(args) if a in ("--bind", "--ro-bind")]
    assert binds and tmp_at[0] < min(binds)
    # and the data folder (here under /tmp) is among the binds
    assert any(args[i + 1] == str(tmp_path) for i in binds)
