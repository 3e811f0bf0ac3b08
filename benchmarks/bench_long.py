"""Long runs: cost per unit of simulated time and peak memory against the length of the run.

Each case runs the command line (``python -m fmu_drill ... --json``) in a fresh subprocess;
its wall time, CPU time (user + system) and peak RSS come from ``os.wait4`` (the child's own
resource usage). Cases:

* ``axial simulate --tau 4.5 --lambda 10 --v0 1`` for t_end = 1e3, 1e4, 1e5 (dimensionless);
* ``coupled simulate --preset anti-resonance`` for t_end = 1e3, 1e4, 1e5 (dimensionless);
* ``cosim`` (SoftSpeed, default FMU parameters) for t_end = 1e2, 1e3, 1e4 s at a 10 ms
  communication step (``--cosim-step``; at the default 1 ms the 1e4 s case takes minutes).

Printed per case: wall and CPU time per unit of simulated time and peak RSS, then the ratios
(time per unit and peak RSS of the longest case over the shortest). Linear cost means a time
ratio near 1; bounded memory a RSS ratio near 1. On a loaded machine the CPU time is the
steadier figure.

A case that runs longer than ``--timeout`` seconds or grows beyond ``--max-rss`` GB is killed
(the peak RSS then is the last one seen) and reported as such, so the benchmark also measures
code that does not finish (``--src DIR`` runs another checkout, e.g. the code before a change:
``git archive <rev> | tar -x -C DIR``).

Usage: python benchmarks/bench_long.py [--quick] [--only axial coupled cosim]
       [--timeout S] [--max-rss GB] [--cosim-step S] [--src DIR] [--json]
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import subprocess
import sys
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
CASES = {
    "axial": (["axial", "simulate", "--tau", "4.5", "--lambda", "10", "--v0", "1"],
              (1e3, 1e4, 1e5)),
    "coupled": (["coupled", "simulate", "--preset", "anti-resonance", "--no-progress"],
                (1e3, 1e4, 1e5)),
    "cosim": (["cosim", "--controller", "softspeed"], (1e2, 1e3, 1e4)),
}


def _vm(pid: int, key: str) -> float:
    try:
        with open(f"/proc/{pid}/status") as f:
            for line in f:
                if line.startswith(key + ":"):
                    return float(line.split()[1]) * 1024.0
    except OSError:
        pass
    return 0.0


def run_case(argv: list[str], timeout: float, max_rss: float, env: dict) -> dict:
    """Run one command in a fresh process (reaped by wait4 for its own resource usage):
    wall, cpu [s], peak RSS [bytes], status and the JSON it printed."""
    t0 = time.perf_counter()
    # cwd: the checkout to run (``python -m`` puts the working folder first on sys.path)
    proc = subprocess.Popen([sys.executable, "-m", "fmu_drill", *argv], stdout=subprocess.PIPE,
                            stderr=subprocess.DEVNULL, env=env, start_new_session=True,
                            cwd=env.get("FMU_DRILL_BENCH_SRC", ROOT))
    os.set_blocking(proc.stdout.fileno(), False)
    chunks, peak, killed = [], 0.0, ""
    while True:
        pid, status, ru = os.wait4(proc.pid, os.WNOHANG)
        try:
            data = proc.stdout.read()
            if data:
                chunks.append(data)
        except (BlockingIOError, TypeError):
            pass
        if pid:
            break
        peak = max(peak, _vm(proc.pid, "VmHWM"))
        if time.perf_counter() - t0 > timeout:
            killed = f"killed after {timeout:g} s"
        elif peak > max_rss:
            killed = f"killed at {peak / 2**30:.2f} GB"
        if killed:
            os.killpg(proc.pid, signal.SIGKILL)
            pid, status, ru = os.wait4(proc.pid, 0)
            break
        time.sleep(0.2)
    proc.returncode = status
    wall = time.perf_counter() - t0
    try:
        rest = proc.stdout.read()
        if rest:
            chunks.append(rest)
    except (BlockingIOError, TypeError, ValueError):
        pass
    peak = max(peak, ru.ru_maxrss * 1024.0)
    res = {"wall": wall, "cpu": ru.ru_utime + ru.ru_stime, "rss": peak,
           "status": killed or ("ok" if status == 0 else f"exit {status >> 8}")}
    if not killed:
        try:
            res["json"] = json.loads(b"".join(chunks).decode().strip().splitlines()[-1])
        except (ValueError, IndexError):
            res["status"] = "no JSON"
    return res


def report(kind: str, rows: list[dict]) -> dict:
    """Print the cases of one kind and their ratios; return the ratios."""
    unit = "s" if kind == "cosim" else "unit"
    prev = None
    for r in rows:
        marg = ""
        if prev is not None and r["status"] == "ok":
            m = (r["cpu"] - prev["cpu"]) / (r["t_end"] - prev["t_end"])
            r["cpu_marginal"] = m
            marg = f" (marginal {m * 1e3:.4f} ms/{unit} since {prev['t_end']:.0e})"
        print(f"{kind:8s} t_end={r['t_end']:8.0e}  wall {r['wall']:8.2f} s  cpu {r['cpu']:8.2f} s"
              f"  cpu/t_end {r['cpu'] / r['t_end'] * 1e3:8.4f} ms/{unit}{marg}  peak RSS "
              f"{r['rss'] / 2**20:8.1f} MB  {r['status']}", flush=True)
        prev = r
    lo, hi = rows[0], rows[-1]
    out = {"cpu_per_unit": (hi["cpu"] / hi["t_end"]) / (lo["cpu"] / lo["t_end"]),
           "wall_per_unit": (hi["wall"] / hi["t_end"]) / (lo["wall"] / lo["t_end"]),
           "rss": hi["rss"] / lo["rss"]}
    head = f"{kind:8s} RATIO {hi['t_end']:.0e} vs {lo['t_end']:.0e}:"
    if all(r["status"] == "ok" for r in rows):
        if len(rows) > 2:
            out["marginal"] = rows[-1]["cpu_marginal"] / rows[1]["cpu_marginal"]
        extra = (f", marginal cpu per unit (last interval / first) {out['marginal']:.2f}"
                 if "marginal" in out else "")
        print(f"{head} cpu per unit {out['cpu_per_unit']:.2f}, wall per unit "
              f"{out['wall_per_unit']:.2f}, peak RSS {out['rss']:.2f}{extra}", flush=True)
    else:
        print(f"{head} the long case did not finish ({hi['status']}); peak RSS so far "
              f"{out['rss']:.2f}x", flush=True)
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--only", nargs="+", choices=list(CASES), default=list(CASES))
    ap.add_argument("--quick", action="store_true", help="skip the longest case of each kind")
    ap.add_argument("--timeout", type=float, default=900.0, help="seconds per case (900)")
    ap.add_argument("--max-rss", type=float, default=4.0, help="GB per case (4)")
    ap.add_argument("--cosim-step", type=float, default=0.01, help="cosim step [s] (0.01)")
    ap.add_argument("--src", default=None, help="checkout to run instead of this one")
    ap.add_argument("--json", action="store_true", help="print one JSON object at the end")
    ap.add_argument("--report", default=None, help="re-print the results a --json run saved")
    a = ap.parse_args(argv)
    if a.report:
        with open(a.report) as f:
            saved = json.loads(f.read().strip().splitlines()[-1])
        for kind, d in saved.items():
            report(kind, d["cases"])
        return 0
    env = dict(os.environ)
    if a.src:
        env["PYTHONPATH"] = os.path.abspath(a.src) + os.pathsep + env.get("PYTHONPATH", "")
        env["FMU_DRILL_BENCH_SRC"] = os.path.abspath(a.src)
    out = {}
    for kind in a.only:
        base, t_ends = CASES[kind]
        if a.quick:
            t_ends = t_ends[:-1]
        extra = ["--step", f"{a.cosim_step:g}"] if kind == "cosim" else []
        # warm-up (numba compile into its cache, FMU build): not measured
        run_case(base + extra + ["--t-end", "1", "--json"], a.timeout, a.max_rss * 2**30, env)
        rows = []
        for t_end in t_ends:
            r = run_case(base + extra + ["--t-end", f"{t_end:g}", "--json"], a.timeout,
                         a.max_rss * 2**30, env)
            r["t_end"] = t_end
            r.pop("json", None)
            rows.append(r)
        out[kind] = {"cases": rows, "ratios": report(kind, rows)}
    if a.json:
        print(json.dumps(out))
    return 0


if __name__ == "__main__":
    sys.exit(main())
