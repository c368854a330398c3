"""Wall-clock time and peak memory of one benchmark stage, on the CPU or on CUDA."""
from __future__ import annotations

import os
import threading
import time


class PeakMemory:
    """Peak memory of one stage: CPU resident set (sampled) or CUDA allocations."""

    def __init__(self, device: str):
        self.device = device
        self._stop = threading.Event()
        self._thread = None
        self.base = self.peak = 0

    @staticmethod
    def rss_bytes() -> int:
        """Resident set size of this process (Linux ``/proc/self/statm``; else the high-water mark).

        Returns
        -------
        int
            Bytes.
        """
        try:
            with open("/proc/self/statm") as handle:
                return int(handle.read().split()[1]) * os.sysconf("SC_PAGE_SIZE")
        except (OSError, ValueError, IndexError):  # not Linux: the process's high-water mark
            import resource

            return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024

    def _sample(self):
        while not self._stop.wait(0.005):
            self.peak = max(self.peak, self.rss_bytes())

    def __enter__(self):
        if self.device == "cuda":
            import torch

            torch.cuda.synchronize()
            torch.cuda.reset_peak_memory_stats()
            self.base = torch.cuda.memory_allocated()
        else:
            self.base = self.peak = self.rss_bytes()
            self._stop.clear()
            self._thread = threading.Thread(target=self._sample, daemon=True)
            self._thread.start()
        return self

    def __exit__(self, *exc):
        if self.device == "cuda":
            import torch

            torch.cuda.synchronize()
            self.peak = torch.cuda.max_memory_allocated()
        else:
            self._stop.set()
            self._thread.join()
            self.peak = max(self.peak, self.rss_bytes())
        return False

    @property
    def mib(self) -> float:
        """Peak above the level at the start of the stage, in MiB."""
        return max(self.peak - self.base, 0) / 2 ** 20


def measure(fn, device: str, repeat: int = 1):
    """(best seconds, peak MiB above the start, the last result) of ``fn()`` on ``device``.

    Each run is wrapped in ``torch.inference_mode`` and :class:`PeakMemory`; on CUDA the
    device is synchronised before the clock stops.

    Parameters
    ----------
    fn : callable
        Called without arguments.
    device : str
        ``"cpu"`` or ``"cuda"``.
    repeat : int, default 1
        Number of runs.

    Returns
    -------
    seconds : float
        The fastest run's wall-clock time.
    peak_mib : float
        The largest peak memory above the start of a run, in MiB.
    result : object
        What the last call of ``fn`` returned.
    """
    import torch

    best, peak, out = float("inf"), 0.0, None
    for _ in range(repeat):
        with PeakMemory(device) as memory:
            start = time.perf_counter()
            with torch.inference_mode():
                out = fn()
            if device == "cuda":
                torch.cuda.synchronize()
            seconds = time.perf_counter() - start
        best, peak = min(best, seconds), max(peak, memory.mib)
    return best, peak, out
