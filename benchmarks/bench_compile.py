"""Compile-time benchmark of every user-facing program.

For each program (a CLI subcommand run in-process, or the public API call a study or a
notebook makes) two fresh interpreters run it, one after the other, with the same empty
persistent-cache directory:

- **cold**: empty cache. Wall time of the first call (trace + lower + compile + run), the
  seconds JAX reports for tracing, lowering to StableHLO and the backend compile (its own
  monitoring events), the number of compiled modules, their StableHLO op count (from
  ``jax_dump_ir_to``), the memory mappings the process gained (``/proc/self/maps``) and the
  peak RSS; then the wall time of a second, warm call in the same process.
- **warm cache**: a new interpreter on the cache the cold run filled: the first call's wall
  time and compile seconds, and how many modules came from the cache. A program with a host
  callback (``throw=True`` solvers, ``eqx.error_if`` under jit) is not looked up or stored
  by JAX and compiles again: the table's "not cacheable" column counts the cold run's
  modules that were neither read from nor written to the cache.

Setup work (the model, a trim, the spec of a design problem) runs before the timed call and
is not counted; its own compiles are excluded by counting only the events during the call.

    python benchmarks/bench_compile.py                      # every program, ~1 h on 2 cores
    python benchmarks/bench_compile.py --only trim modes    # a subset
    python benchmarks/bench_compile.py --list

Writes benchmarks/results/bench_compile.json (merged per program with an earlier file, so a
subset run updates its rows) and prints one table. docs/performance.md keeps the table.
"""

import argparse
import json
import os
import re
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
OUT = HERE / "results" / "bench_compile.json"


# ---------------------------------------------------------------- the programs (child side)
def _model():
    import motovg_jax as mv
    from motovg_jax.models import SELModel

    return SELModel(mv.calibrated_parameters())


def _cli(*argv):
    def call():
        import contextlib
        import io

        from motovg_jax.app.cli import main

        with contextlib.redirect_stdout(io.StringIO()):
            rc = main(list(argv))
        if rc not in (0, None):
            raise RuntimeError(f"motovg {' '.join(argv)} exited {rc}")
    return call


def _tmp():
    return tempfile.mkdtemp(prefix="bench_compile_")


def setup_trim():
    return _cli("trim", "--speed", "75", "--roll", "15", "--json")


def setup_modes():
    return _cli("modes", "--speed", "75", "--roll", "15", "--json")


def setup_modes_controlled():
    return _cli("modes", "--speed", "75", "--roll", "15", "--controlled", "--json")


def setup_sweep():
    return _cli("sweep", "--roll", "15", "30", "45", "--n", "69", "--out", _tmp(), "--json")


def setup_nyquist():
    return _cli("nyquist", "--speed", "75", "--roll", "15", "--out",
                os.path.join(_tmp(), "nyquist.png"), "--json")


def setup_modes_fused():
    return _cli("modes", "--speed", "75", "--roll", "15", "--route", "fused", "--json")


def setup_sweep_kernel():
    return _cli("sweep", "--roll", "15", "30", "45", "--n", "69", "--route", "kernel",
                "--out", _tmp(), "--json")


def setup_nyquist_fused():
    return _cli("nyquist", "--speed", "75", "--roll", "15", "--route", "fused", "--out",
                os.path.join(_tmp(), "nyquist.png"), "--json")


def setup_force():
    return _cli("force", "--speed", "75", "--roll", "15", "--out", _tmp(), "--json")


def setup_simulate():
    return _cli("simulate", "--speed", "30", "--duration", "1", "--out",
                os.path.join(_tmp(), "sim.npz"), "--json")


def setup_sensitivity():
    return _cli("sensitivity", "--speed", "75", "--roll", "15", "--json")


def setup_sensitivity_reverse():
    import numpy as np

    from motovg_jax import analysis as an

    model = _model()
    tr, named = an.named_modes_at(model, 75.0, np.deg2rad(15.0))
    refs = {"weave": named["weave"], "wobble": named["wobble"]}
    return lambda: an.mode_sensitivities(model, tr, refs, mode="reverse")


def _design_problem():
    import numpy as np

    from motovg_jax import design as D

    model = _model()
    spec = D.spec_at_points(model, [(75.0, np.deg2rad(15.0)), (65.0, np.deg2rad(30.0))])
    return D, model, spec


def setup_design_value():
    import motovg_jax as mv

    D, model, spec = _design_problem()
    comp = mv.CompensatorParams()
    return lambda: D.grid_outputs(D.design_vector(), model, comp, spec)


def setup_design_jacobian():
    import motovg_jax as mv

    D, model, spec = _design_problem()
    comp = mv.CompensatorParams()
    return lambda: D.grid_outputs_and_jacobian(D.design_vector(), model, comp, spec)


def setup_design_reverse():
    import motovg_jax as mv

    D, model, spec = _design_problem()
    comp = mv.CompensatorParams()
    cfg, sref = D.LossConfig(), 0.0794
    return lambda: D.grid_loss_and_gradient(D.design_vector(), model, comp, spec, cfg, sref)


PROGRAMS = {
    "trim": (setup_trim, "motovg trim --speed 75 --roll 15 --json"),
    "modes": (setup_modes, "motovg modes --speed 75 --roll 15 --json"),
    "modes_controlled": (setup_modes_controlled, "motovg modes ... --controlled --json"),
    "modes_fused": (setup_modes_fused, "motovg modes ... --route fused --json"),
    "sweep": (setup_sweep, "motovg sweep --roll 15 30 45 --n 69 (the grid program)"),
    "sweep_kernel": (setup_sweep_kernel, "motovg sweep ... --route kernel"),
    "nyquist": (setup_nyquist, "motovg nyquist --speed 75 --roll 15"),
    "nyquist_fused": (setup_nyquist_fused, "motovg nyquist ... --route fused"),
    "force": (setup_force, "motovg force --speed 75 --roll 15 (Figs 12-13)"),
    "simulate": (setup_simulate, "motovg simulate --speed 30 --duration 1"),
    "sensitivity": (setup_sensitivity, "motovg sensitivity --speed 75 --roll 15 (forward)"),
    "sensitivity_reverse": (setup_sensitivity_reverse, "mode_sensitivities(mode='reverse')"),
    "design_value": (setup_design_value, "design.grid_outputs (2 points)"),
    "design_jacobian": (setup_design_jacobian, "design.grid_outputs_and_jacobian (8 dirs)"),
    "design_reverse": (setup_design_reverse, "design.grid_loss_and_gradient (reverse)"),
}


def _maps():
    try:
        with open("/proc/self/maps") as fh:
            return sum(1 for _ in fh)
    except OSError:
        return -1


def _hlo_ops(folder):
    """StableHLO op count of the modules JAX dumped (one count per module file)."""
    pat = re.compile(r"=\s*(\"?)(stablehlo|chlo|mhlo)\.")
    sizes = []
    for f in sorted(Path(folder).glob("*.mlir")):
        if "compile" in f.name or f.name.endswith(".mlir"):
            with open(f, errors="replace") as fh:
                sizes.append(sum(1 for line in fh if pat.search(line)))
    return sizes


def child(name, cache_dir, dump_dir):
    os.environ.setdefault("JAX_PLATFORMS", "cpu")
    os.environ.pop("MOTOVG_NO_CACHE", None)
    os.environ["MOTOVG_CACHE_DIR"] = cache_dir
    import jax

    jax.config.update("jax_enable_x64", True)
    import motovg_jax as mv

    mv.enable_compilation_cache(cache_dir)
    call = PROGRAMS[name][0]()  # setup: not timed

    events = {"trace_s": 0.0, "lower_s": 0.0, "compile_s": 0.0, "modules": 0,
              "cache_requests": 0, "cache_hits": 0, "cache_writes": 0}
    recording = [False]

    def on_duration(ev, secs, **kw):
        if not recording[0]:
            return
        if ev == "/jax/core/compile/jaxpr_trace_duration":
            events["trace_s"] += secs
        elif ev == "/jax/core/compile/jaxpr_to_mlir_module_duration":
            events["lower_s"] += secs
        elif ev == "/jax/core/compile/backend_compile_duration":
            events["compile_s"] += secs
            events["modules"] += 1

    def on_event(ev, **kw):
        if not recording[0]:
            return
        if ev == "/jax/compilation_cache/compile_requests_use_cache":
            events["cache_requests"] += 1
        elif ev == "/jax/compilation_cache/cache_hits":
            events["cache_hits"] += 1
        elif ev == "/jax/compilation_cache/cache_misses":  # JAX records it when it writes
            events["cache_writes"] += 1

    jax.monitoring.register_event_duration_secs_listener(on_duration)
    jax.monitoring.register_event_listener(on_event)
    jax.config.update("jax_dump_ir_to", dump_dir)
    jax.config.update("jax_dump_ir_modes", "stablehlo")
    m0 = _maps()
    recording[0] = True
    t0 = time.perf_counter()
    jax.block_until_ready(call())
    first = time.perf_counter() - t0
    recording[0] = False
    m1 = _maps()
    jax.config.update("jax_dump_ir_to", "")
    t0 = time.perf_counter()
    jax.block_until_ready(call())
    second = time.perf_counter() - t0
    ops = _hlo_ops(dump_dir)
    res = dict(events, first_call_s=first, second_call_s=second, maps_added=m1 - m0,
               maps_total=m1, peak_rss_gb=resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
               / 1024**2, hlo_modules=len(ops), hlo_ops_total=sum(ops),
               hlo_ops_largest=max(ops) if ops else 0)
    print("BENCH_COMPILE_RESULT " + json.dumps(res))


# ---------------------------------------------------------------- driver
def _run_child(name, cache_dir, timeout):
    dump = tempfile.mkdtemp(prefix="bench_compile_ir_")
    cmd = [sys.executable, __file__, "--child", name, "--cache", cache_dir, "--dump", dump]
    t0 = time.perf_counter()
    try:
        r = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout)
    except subprocess.TimeoutExpired:
        return {"error": f"timed out after {timeout} s"}
    wall = time.perf_counter() - t0
    for line in r.stdout.splitlines():
        if line.startswith("BENCH_COMPILE_RESULT "):
            res = json.loads(line.split(" ", 1)[1])
            res["process_wall_s"] = wall
            return res
    tail = (r.stdout[-800:] + r.stderr[-1500:]).strip().splitlines()
    return {"error": f"exit {r.returncode}: " + (tail[-1] if tail else "no output")}


def _fmt(v, spec):
    return "-" if v is None else format(v, spec)


def table(rows):
    head = ("| program | cold first call (s) | of which compile (s) | modules | HLO ops "
            "(largest) | maps added | peak RSS (GB) | warm call (s) | warm-cache first call "
            "(s) | modules from the cache / not cacheable |")
    lines = [head, "|" + "---|" * 10]
    for name, r in rows.items():
        c, w = r.get("cold", {}), r.get("warm_cache", {})
        if "error" in c:
            lines.append(f"| {name} | {c['error']} |" + " |" * 8)
            continue
        comp = c.get("trace_s", 0) + c.get("lower_s", 0) + c.get("compile_s", 0)
        lines.append(
            f"| {name} | {_fmt(c.get('first_call_s'), '.1f')} | {comp:.1f} | "
            f"{c.get('modules', '-')} | {c.get('hlo_ops_total', '-')} "
            f"({c.get('hlo_ops_largest', '-')}) | {c.get('maps_added', '-')} | "
            f"{_fmt(c.get('peak_rss_gb'), '.1f')} | {_fmt(c.get('second_call_s'), '.3f')} | "
            + (f"{w['error']} | - |" if "error" in w else
               f"{_fmt(w.get('first_call_s'), '.1f')} | {w.get('cache_hits', '-')} / "
               f"{c.get('modules', 0) - c.get('cache_hits', 0) - c.get('cache_writes', 0)} |"))
    return "\n".join(lines)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--only", nargs="+", choices=sorted(PROGRAMS), help="programs to run")
    ap.add_argument("--list", action="store_true", help="list the programs and exit")
    ap.add_argument("--table", action="store_true", help="print the table of the JSON file")
    ap.add_argument("--timeout", type=float, default=1800.0, help="per process, s")
    ap.add_argument("--out", default=str(OUT))
    ap.add_argument("--child", help=argparse.SUPPRESS)
    ap.add_argument("--cache", help=argparse.SUPPRESS)
    ap.add_argument("--dump", help=argparse.SUPPRESS)
    a = ap.parse_args(argv)
    if a.child:
        child(a.child, a.cache, a.dump)
        return 0
    if a.list:
        for k, (_, what) in PROGRAMS.items():
            print(f"{k:22s} {what}")
        return 0
    names = a.only or list(PROGRAMS)
    out = Path(a.out)
    rows = json.loads(out.read_text())["programs"] if out.exists() else {}
    if a.table:
        print(table({k: rows[k] for k in PROGRAMS if k in rows}))
        return 0
    for name in names:
        cache = tempfile.mkdtemp(prefix="bench_compile_cache_")
        print(f"{name}: cold ...", file=sys.stderr, flush=True)
        cold = _run_child(name, cache, a.timeout)
        print(f"{name}: warm cache ...", file=sys.stderr, flush=True)
        warm = _run_child(name, cache, a.timeout) if "error" not in cold else {}
        rows[name] = {"what": PROGRAMS[name][1], "cold": cold, "warm_cache": warm,
                      "measured": time.strftime("%Y-%m-%d %H:%M")}
        tmp = out.with_suffix(".json.tmp")
        tmp.write_text(json.dumps({"machine": f"{os.cpu_count()} CPU cores", "programs": rows},
                                  indent=1, allow_nan=False))
        os.replace(tmp, out)
    print(table({k: rows[k] for k in names}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
