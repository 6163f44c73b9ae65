"""Child process for bench/latency.py: one fresh interpreter; times the imports, then one real
compile_source run split by stage (bench/_pipeline.StageClock), then the write. Prints one JSON
line. Not a test module."""
import time

T0 = time.perf_counter()
import gc  # noqa: E402
import sys  # noqa: E402

from azeec.cli import one_thread_per_library  # noqa: E402

one_thread_per_library()   # as the `azeec` command starts (azeec.cli.run): one BLAS thread, no collector
gc.disable()
times = {}
mark = T0


def lap(name):
    global mark
    now = time.perf_counter()
    times[name] = now - mark
    mark = now


import azeec.cli.app  # noqa: E402,F401  (what the `azeec` script loads before any command)
lap("imports: azeec.cli.app")
import azeec.cli.commands, azeec.compiler, azeec.data.library, azeec.data.morphset, azeec.language.parse, azeec.pipeline.resolve  # noqa: E401,E402
import azeec.pipeline.keys, azeec.pipeline.schedule, azeec.gltf.avatar, azeec.gltf.export, azeec.base.output  # noqa: E401,E402
lap("imports: the commands and stages (+ numpy, lark, ...)")
import json  # noqa: E402
from pathlib import Path  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _pipeline import run_stages  # noqa: E402
from azeec.compiler import Options  # noqa: E402
lap("bench helper")

src, out = Path(sys.argv[1]), Path(sys.argv[2])
sample = float(sys.argv[3]) if len(sys.argv) > 3 else None
stages, info = run_stages(src.read_text("utf-8"), str(src), Options(sample_fps=sample), output=out)
for k, v in stages.items():
    times[k] = v
info.pop("_glb")
print(json.dumps({"times": times, "info": info, "total_in_process": time.perf_counter() - T0,
                  "modules": sorted(m for m in sys.modules if m.split(".")[0] not in sys.stdlib_module_names)}))
