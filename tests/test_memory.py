"""The file commands' allocator setting (pp3rss.memory): freed piece-sized blocks are reused,
not faulted in again, and the program asks for it before a file command only."""
import os
import platform
import subprocess
import sys

import pytest

import pp3rss.cli as cli

# ten 1.5 MB arrays (the size of check's admissibility columns of a piece) allocated and freed
# 20 times after a first round: 20 * 10 * 1.5 MB of pages touched
_FAULTS = r"""
import resource, sys, numpy as np
if sys.argv[1] == "retain":
    from pp3rss.memory import retain_freed_memory
    assert retain_freed_memory()
def piece():
    a = [np.ones(196_608) for _ in range(10)]
    del a
piece()
f0 = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
for _ in range(20):
    piece()
print(resource.getrusage(resource.RUSAGE_SELF).ru_minflt - f0)
"""
PAGES = 20 * 10 * 196_608 * 8 // os.sysconf("SC_PAGE_SIZE")


def _faults(mode):
    env = {k: v for k, v in os.environ.items() if k != "GLIBC_TUNABLES"}
    r = subprocess.run([sys.executable, "-c", _FAULTS, mode], capture_output=True, text=True,
                       env=env, check=True)
    return int(r.stdout.split()[-1])


@pytest.mark.skipif(platform.libc_ver()[0] != "glibc", reason="glibc's malloc only")
def test_freed_blocks_are_reused_without_page_faults():
    """By default glibc returns the freed blocks and every round faults its pages in again
    (about one fault per page: the baseline shows that this test can fail); with
    retain_freed_memory the rounds reuse them."""
    assert _faults("default") > PAGES // 2
    assert _faults("retain") < PAGES // 100


def test_the_program_retains_memory_for_file_commands_only(monkeypatch):
    """run() asks for the setting before a file command (before its first allocation: before
    main), not before the other commands."""
    import pp3rss.memory as memory
    calls = []
    monkeypatch.setattr(memory, "retain_freed_memory", lambda: calls.append("retain"))
    monkeypatch.setattr(cli, "main", lambda argv: calls.append(argv[0]) or 0)

    def quick_exit(status):
        calls.append(("_exit", status))
        raise SystemExit(status)
    monkeypatch.setattr(os, "_exit", quick_exit)
    for command in sorted(cli.QUICK_EXIT):
        calls.clear()
        with pytest.raises(SystemExit):
            cli.run([command])
        assert calls == ["retain", command, ("_exit", 0)]
    calls.clear()
    with pytest.raises(SystemExit):
        cli.run(["report"])
    assert calls == ["report"]
