"""Long computations that report progress and can be cancelled.

A progress callback takes the fraction done (0..1) of the step it was given; it may raise
Cancelled to stop the work. None means nobody listens. Job runs work in a thread, so Blender's
UI stays responsive while numpy (which releases the GIL) does the heavy part.
"""
import threading

__all__ = ["Cancelled", "span", "report", "Job"]


class Cancelled(Exception):
    """Raised inside work whose job was cancelled."""


def span(progress, lo, hi):
    """A callback for a sub-step covering [lo, hi] of `progress`'s range (None stays None)."""
    if progress is None:
        return None
    return lambda fraction: progress(lo + (hi - lo) * min(max(fraction, 0.0), 1.0))


def report(progress, fraction):
    if progress is not None:
        progress(fraction)


class Job:
    """work(progress) in a background thread: poll `done`, `fraction`; cancel() stops it at
    its next progress report; `result`, `error` and `cancelled` tell how it ended."""

    def __init__(self, work):
        self.fraction, self.result, self.error, self.cancelled = 0.0, None, None, False
        self._stop = threading.Event()
        self._work = work
        self._thread = threading.Thread(target=self._run, name="basis-lighting-job", daemon=True)
        self._thread.start()

    def _progress(self, fraction):
        if self._stop.is_set():
            raise Cancelled
        self.fraction = max(self.fraction, fraction)

    def _run(self):
        try:
            self.result = self._work(self._progress)
            self.fraction = 1.0
        except Cancelled:
            self.cancelled = True
        except Exception as err:  # handed to the main thread, which reports it
            self.error = err

    @property
    def done(self):
        return not self._thread.is_alive()

    def cancel(self):
        self._stop.set()

    def wait(self, timeout=None):
        self._thread.join(timeout)
        return self.done
