"""Long computations that report progress and can be cancelled.

A progress callback takes the fraction done (0..1) of the step it was given; it may raise
Cancelled to stop the work. None means nobody listens. Job runs work in a thread, so Blender's
UI stays responsive while numpy (which releases the GIL) does the heavy part. Work that calls
bpy stays on Blender's thread as a generator of fractions done, which Steps advances a slice at a
time from the operator's event loop (drain runs one to its end).
"""
import threading
import time

__all__ = ["Cancelled", "span", "report", "drain", "within", "Job", "Steps"]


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


def drain(steps, progress=None):
    """Runs a generator of fractions done to its end, reporting them; gives what it returns."""
    while True:
        try:
            report(progress, next(steps))
        except StopIteration as stop:
            return stop.value


def within(steps, lo, hi):
    """A generator of fractions done, mapped into [lo, hi] of a larger one; returns what it returns."""
    while True:
        try:
            fraction = next(steps)
        except StopIteration as stop:
            return stop.value
        yield lo + (hi - lo) * fraction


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


class Steps:
    """A Job's face for work that must stay on Blender's thread (it calls bpy): a generator of
    fractions done, advanced by the caller's event loop a time slice at a time."""

    def __init__(self, steps):
        self.fraction, self.result, self.error, self.cancelled, self.done = 0.0, None, None, False, False
        self._steps = steps

    def advance(self, seconds):
        """Runs steps for about `seconds` (at least one), unless done."""
        end = time.monotonic() + seconds
        while not self.done:
            try:
                self.fraction = next(self._steps)
            except StopIteration as stop:
                self.result, self.fraction, self.done = stop.value, 1.0, True
            except Exception as err:  # reported by the caller, as a Job's
                self.error, self.done = err, True
            if time.monotonic() > end:
                return

    def cancel(self):
        self._steps.close()
        self.cancelled = self.done = True

    def wait(self, timeout=None):
        return self.done
