"""A batch worker process (`convert --jobs N` starts N): {"ready": true} on stdout once it has
started, then one JSON task per line on stdin, {"path": ..., "opts": {...}}, and one JSON answer
per line on stdout. It runs the bpy-free core only, so any Python with numpy and OpenImageIO
runs it, Blender's own included."""
import json
import os
import sys


def answer(conversion, path, opts):
    try:
        return {"path": path, "ok": True, "summary": conversion.summary(conversion.convert_image(path, opts))}
    except (ValueError, OSError, MemoryError) as err:
        return {"path": path, "ok": False, "reason": conversion.reason(err)}


if __name__ == "__main__":
    here = os.path.dirname(os.path.abspath(__file__))
    sys.path.insert(0, os.path.join(here, os.pardir, os.pardir, os.pardir))  # the extension's root
    from addon.core.record import conversion
    print(json.dumps({"ready": True}), flush=True)  # a task's --timeout runs from here, not from the start
    for line in sys.stdin:
        task = json.loads(line)
        print(json.dumps(answer(conversion, task["path"], task["opts"])), flush=True)
