"""The batch run's record, DIR/index.json: one entry per input (path, content hash, status, error,
output files). It is written atomically when the run starts, as it goes (at most every INTERVAL
seconds) and at the end, so a run killed at any moment leaves a valid one."""
import json
import os
import time

from .. import files
from . import conversion

__all__ = ["NAME", "INTERVAL", "Index"]

NAME = "index.json"
INTERVAL = 0.5  # seconds between rewrites while the run goes: 1,000 inputs cost no quadratic time


class Index:
    """index.json of one run; done() records each input as it finishes."""

    def __init__(self, inputs, opts):
        self.path, self.opts = os.path.join(opts["out"], NAME), opts
        self.entries = {p: {"input": os.path.abspath(p), "status": "pending"} for p in inputs}
        self.finished, self._written = False, 0.0
        self.write()

    def done(self, path, status, error=None):
        """status: "converted", "skipped" or "failed" (with the error's text)."""
        entry = self.entries[path]
        record = conversion.recorded(path, self.opts) if status != "failed" else {}
        digest = record.get("input_sha256") or (files.sha256(path) if os.path.isfile(path) else None)
        made = [] if status == "failed" else [o for o in conversion.outputs(path, self.opts) if os.path.isfile(o)]
        entry.update(status=status, sha256=digest, outputs=made)
        if error is not None:
            entry["error"] = error
        if time.monotonic() - self._written >= INTERVAL:
            self.write()

    def close(self):
        self.finished = True
        self.write()

    def write(self):
        doc = {"format_version": 1, "parameters": conversion.parameters(self.opts), "finished": self.finished,
               "inputs": list(self.entries.values())}
        files.write_atomic(self.path, json.dumps(doc, indent=1) + "\n")
        self._written = time.monotonic()
