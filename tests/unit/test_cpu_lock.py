"""Several lockstep flights on one machine each get a core of their own (ftc_sitl.sitl
cpu_lock): a core is held while its descriptor is open, in this process or another."""

from __future__ import annotations

import os
import subprocess
import sys

from ftc_sitl.sitl import cpu_lock

# numbers no real flight's lock uses: the suite's other workers pin on the real cores
CORES = (90001, 90002)


def test_each_holder_gets_another_core_and_a_closed_one_is_free_again():
    first = cpu_lock(CORES)
    second = cpu_lock(CORES)
    assert first is not None and second is not None
    assert (first[0], second[0]) == CORES
    try:
        assert cpu_lock(CORES) is None  # every core held: the flight is left unpinned
        # another process sees the same holds (the lock is the machine's, not this process's)
        probe = ("from ftc_sitl.sitl import cpu_lock; "
                 f"got = cpu_lock({CORES!r}); print(got and got[0])")
        out = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True,
                             check=True, timeout=60)
        assert out.stdout.strip() == "None"
        os.close(first[1])
        again = cpu_lock(CORES)
        assert again is not None and again[0] == CORES[0]
        os.close(again[1])
    finally:
        os.close(second[1])
