"""The loop's own cost per physics step beside bare MuJoCo, the bench's three ratios in one process.

Usage::

    PYTHONPATH=. nice -n 10 python benchmarks/loop_overhead.py [--which single,batch,rotor,pid]
        [--repeats 5] [--duration 5] [--batch-duration 1] [--runs 256] [--work]

For each figure, the closed loop and its bare MuJoCo baseline (the bench's own functions,
:mod:`quad_ctrl.studies.bench`: ``ratio`` = paper single run of ``composite`` against a Python
loop of untimed ``mj_step``; ``batch_ratio`` = 256 paper runs against bare ``mjb_step`` of the
same shards; ``rotor_batch_ratio`` / ``_pid`` = 256 runs of ``gust.toml`` with control at the
physics rate) are timed interleaved, repeat by repeat. Printed per figure: each repeat's
ratio, the median ratio (the bench's statistic), the median steps/s of both, and the loop's own
time per vehicle-step in ns, 1/closed - 1/bare (the median repeat's; an estimate: the loop's
work and MuJoCo's interleave in one thread, so cache effects are in it). The load
(``os.getloadavg``, 1 min) is printed before and after.

``--work``: the loop's own work alone, by this thread's CPU time (``time.thread_time``: little
disturbed by other work on the machine). The same drivers run with MuJoCo's step replaced by a
C function that only advances each simulation's time by h (the state stays the initial one, so
every branch is the hover's), on the first shard of the same group (a single run: its one
vehicle), window by window as the loop's (the window fills not timed); beside it, the real
``mj_step`` / ``mjb_step`` of that shard by the same clock. Printed: ns per vehicle-step of
each, the best of the repeats, and bare / (bare + work), the ratio they predict.
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np
from numba import carray, cfunc, njit, types
from numba.extending import intrinsic

from quad_ctrl import load_scenario
from quad_ctrl.paths import scenarios_dir
from quad_ctrl.sim import drivers
from quad_ctrl.sim import loop as L
from quad_ctrl.sim.untimed import untimed
from quad_ctrl.studies import bench as B


@intrinsic
def _doubles(typingctx, address):
    """An int64 address as a double pointer."""
    sig = types.CPointer(types.float64)(address)

    def codegen(context, builder, signature, args):
        return builder.inttoptr(args[0], context.get_value_type(signature.return_type))

    return sig, codegen


@cfunc(types.int32(types.int64, types.int64, types.int32, types.int32, types.int32))
def _fake_mjb_step(b, ids, nid, nstep, stage):
    """b: [nsim, h, t_0 .. t_nsim-1]; every time advanced by h."""
    head = carray(_doubles(b), (2,))
    n = int(head[0])
    t = carray(_doubles(b), (2 + n,))
    for k in range(n):
        t[2 + k] += head[1]
    return 0


@cfunc(types.int32(types.int64, types.int64, types.uint64, types.uint64))
def _fake_step(m, d, err, time_out):
    """m: [h]; the time advanced by h."""
    carray(_doubles(time_out), (1,))[0] += carray(_doubles(m), (1,))[0]
    return 0


@njit
def _bare_single_compiled(step, m_ptr, d_ptr, errbuf, tbuf, n):
    """N trapped ``mj_step`` calls from compiled code, as :func:`drivers.drive_single` makes."""
    for _ in range(n):
        step(m_ptr, d_ptr, errbuf.ctypes.data, tbuf.ctypes.data)


def _work(runs: list, repeats: int) -> tuple[float, float]:
    """(work, bare) ns per vehicle-step by this thread's CPU time, the best of the repeats."""
    sig_b = drivers._MJB_STEP_SIG
    sig_s = drivers._STEP_SIG
    fake_b = drivers.CFunction(_fake_mjb_step.address, sig_b, _fake_mjb_step)
    fake_s = drivers.CFunction(_fake_step.address, sig_s, _fake_step)
    best_w, best_b = np.inf, np.inf
    for _ in range(repeats):
        g = B._group(runs)
        law = g.law_update
        n = int(g.n_max)
        work = bare = 0.0
        vsteps = 0
        with untimed():
            if g.shards is None:
                hbuf = np.array([g.h])
                tbuf = np.zeros(1)
                for i0 in range(0, n + 1, g.window):
                    i_end = min(i0 + g.window, n + 1)
                    g._fill_window(i0, i_end)
                    a = g.loop_arrays(i0)
                    c0 = time.thread_time()
                    code, _ = drivers.drive_single(
                        law, fake_s, hbuf.ctypes.data, 0, i0, i_end, False, tbuf, g.errbuf, a
                    )
                    work += time.thread_time() - c0
                vsteps = n
                g = B._group(runs)  # a fresh one: the initial state and controls
                m_ptr, d_ptr = g.model._address, g.data._address
                _bare_single_compiled(drivers.step_fn(), m_ptr, d_ptr, g.errbuf, tbuf, 1)
                c0 = time.thread_time()  # the real step from the configured initial state
                _bare_single_compiled(drivers.step_fn(), m_ptr, d_ptr, g.errbuf, tbuf, n)
                bare = time.thread_time() - c0
            else:
                sh = g.shards[0]
                nsim = sh.k1 - sh.k0
                buf = np.zeros(2 + nsim)
                buf[0], buf[1] = nsim, g.h
                tbuf = buf[2:].reshape(nsim, 1)
                bstat = np.zeros(nsim, np.int32)
                for i0 in range(0, n + 1, g.window):
                    i_end = min(i0 + g.window, n + 1)
                    g._fill_window(i0, i_end)
                    a = sh.args(g, i0)
                    c0 = time.thread_time()
                    code, _, _ = drivers.drive_batch(
                        law, fake_b, buf.ctypes.data, i0, i_end, False, tbuf, bstat, a
                    )
                    work += time.thread_time() - c0
                vsteps = n * nsim
                g = B._group(runs)  # a fresh one: the initial state and controls
                c0 = time.thread_time()
                drivers.bare_batch(drivers.mjb_step_fn(), g.shards[0].batch.address, n)
                bare = time.thread_time() - c0
        if code not in (0, 1):  # OK or COMPLETED
            raise RuntimeError(f"work-only run ended with code {code}")
        best_w = min(best_w, work / vsteps * 1e9)
        best_b = min(best_b, bare / vsteps * 1e9)
    return best_w, best_b


def _figure(closed, bare, repeats: int) -> tuple[list[float], float, float, float]:
    rs, cs, bs = [], [], []
    for _ in range(repeats):
        b = bare()
        c = closed()
        rs.append(c / b)
        cs.append(c)
        bs.append(b)
    k = sorted(range(repeats), key=rs.__getitem__)[(repeats - 1) // 2]
    return rs, rs[k], cs[k], bs[k]


def main() -> None:
    """Run the figures named by --which and print them."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--which", default="single,batch,rotor,pid")
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--duration", type=float, default=5.0, help="single run [s]")
    ap.add_argument("--batch-duration", type=float, default=1.0, help="each batched run [s]")
    ap.add_argument("--runs", type=int, default=256, help="runs per batch")
    ap.add_argument("--work", action="store_true", help="the loop's own work alone (CPU time)")
    args = ap.parse_args()
    print(f"load before: {os.getloadavg()[0]:.2f}")
    paper = load_scenario(scenarios_dir() / "paper.toml")
    gust = load_scenario(scenarios_dir() / "gust.toml")
    g = B._with(gust, duration=args.batch_duration, control={"period": gust.file.physics.timestep})
    figures = {}
    works = {}
    for name in args.which.split(","):
        if name == "single":
            sc = B._with(paper, duration=args.duration)
            L.run_loop([(sc, "composite")])
            works[name] = [(sc, "composite")]
            figures[name] = (
                lambda sc=sc: B._time_group([(sc, "composite")]),
                lambda sc=sc: B._bare_single(sc, "composite"),
            )
        elif name == "batch":
            pb = B._with(paper, duration=args.batch_duration)
            runs = [(pb, "composite")] * args.runs
            L.run_loop(runs[: B._WARM])
            works[name] = runs
            figures[name] = (
                lambda runs=runs: B._time_group(runs),
                lambda pb=pb: B._bare_batch(pb, "composite", args.runs),
            )
        elif name in ("rotor", "pid"):
            lab = "composite" if name == "rotor" else "pid"
            gr = [(g, lab)] * args.runs
            L.run_loop(gr[: B._WARM])
            works[name] = gr
            figures[name] = (
                lambda gr=gr: B._time_group(gr),
                lambda lab=lab: B._bare_batch(g, lab, args.runs),
            )
        else:
            raise SystemExit(f"--which: unknown figure {name!r} (single, batch, rotor, pid)")
    t0 = time.perf_counter()
    if args.work:
        for name, runs in works.items():
            w, b = _work(runs, args.repeats)
            print(
                f"{name:6s} work {w:,.0f} ns per vehicle-step, mj step {b:,.0f} ns; "
                f"bare / (bare + work) = {b / (b + w):.4f}"
            )
        figures = {}
    for name, (closed, bare) in figures.items():
        rs, r, c, b = _figure(closed, bare, args.repeats)
        over = (1.0 / c - 1.0 / b) * 1e9
        print(
            f"{name:6s} ratio median {r:.4f} (repeats {', '.join(f'{x:.3f}' for x in rs)}); "
            f"closed {c:,.0f} steps/s, bare {b:,.0f} steps/s; "
            f"loop's own time {over:,.0f} ns per vehicle-step (bare {1e9 / b:,.0f} ns)"
        )
    print(f"load after: {os.getloadavg()[0]:.2f}; {time.perf_counter() - t0:.0f} s timed")


if __name__ == "__main__":
    main()
