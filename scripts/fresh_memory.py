#!/usr/bin/env python3
"""How fast this machine hands a process fresh memory: the first touch of N MiB (default 256)
of new anonymous memory in huge pages, in GB/s, against touching it again.

On a virtual machine whose balloon reports free pages to the host (Linux's page_reporting,
as on the machines here), memory that has stayed free a second or two goes back to the host
and a first touch faults it in from there. Here that ran at 0.26-1 GB/s, against 15-22 GB/s
for memory the machine had just used, and two processes at once got no more than one. A
held 200^3 run touches 0.76-0.8 GB of fresh memory (a streamed one about a third of that),
so at the low end that is 2-3 s of CPU on either thread count, which moves the
two-against-one ratio: the benchmark scripts print this before and after their runs to tell
such a stretch.

    python3 scripts/fresh_memory.py [MIB]
"""
import mmap
import sys
import time

size = (int(sys.argv[1]) if len(sys.argv) > 1 else 256) << 20
m = mmap.mmap(-1, size)
if hasattr(mmap, "MADV_HUGEPAGE"):
    m.madvise(mmap.MADV_HUGEPAGE)
times = []
for value in (1, 2):
    t = time.perf_counter()
    for i in range(0, size, 4096):
        m[i] = value
    times.append(time.perf_counter() - t)
# The second pass is the loop alone: no page is new.
fault = max(times[0] - times[1], 1e-9)
print(f"fresh memory: {size / 1e9 / fault:.2f} GB/s at first touch "
      f"({size >> 20} MiB in {times[0]:.3f} s, {times[1]:.3f} s again)")
