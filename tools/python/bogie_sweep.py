"""`bogie sweep` on a Dask cluster: scenario chunks go to the workers, each worker runs
the `bogie` binary on its chunk, and the results are gathered into the same Parquet
summary as a local sweep.

    python -m bogie_sweep [--scheduler tcp://HOST:8786] (--ssp FILE | --in-process) \\
        --scenarios TABLE.csv --out DIR [--chunk N] [--workers N] [--output SPEC]...

(run it with `tools/python` on PYTHONPATH). Without --scheduler it starts a
LocalCluster on this machine (one single-threaded worker process per core, TCP).

- The table is checked first, by `bogie sweep --check` (one line per bad row, nothing
  runs if a row is bad).
- Chunks are named by the run ids they hold. A worker runs
  `bogie sweep --jobs 1 --scenarios CHUNK.csv` in a folder of its own and returns
  the chunk's summary.parquet as bytes; the client writes it to DIR/parts/<chunk>.parquet
  (temporary file, then rename). A task whose worker dies is run again elsewhere by
  the scheduler; a part is written once, and the gathered summary keeps each run
  id once, in table order: no scenario is lost or counted twice.
- A sweep started again on the same DIR skips the runs its parts already hold.
- The SSP file is sent to the workers with the tasks (no shared file system needed);
  the `bogie` binary must be on each worker (--bogie PATH, else $BOGIE_BIN, else
  `bogie` on PATH).
"""

import argparse
import csv
import hashlib
import io
import math
import os
import pathlib
import shutil
import subprocess
import sys
import tempfile
import time

ROOT = pathlib.Path(__file__).resolve().parent.parent.parent


def default_bogie():
    """The binary: $BOGIE_BIN, the workspace's release build, or `bogie` on PATH."""
    if os.environ.get("BOGIE_BIN"):
        return os.environ["BOGIE_BIN"]
    built = pathlib.Path(os.environ.get("CARGO_TARGET_DIR", ROOT / "target")) / "release" / "bogie"
    if built.exists():
        return str(built)
    return shutil.which("bogie") or "bogie"


def read_table(path):
    """Header and rows of the scenario table, each row with its run id filled in (the
    id `bogie sweep` gives a row without one: its number), so that a chunk keeps the
    ids of the whole table."""
    with open(path, newline="") as f:
        rd = csv.reader(f)
        header = [h.strip() for h in next(rd)]
        rows = [r for r in rd]
    if "run" not in header:
        header = ["run"] + header
        rows = [[str(i + 1)] + r for i, r in enumerate(rows)]
    k = header.index("run")
    for i, r in enumerate(rows):
        if not r[k].strip():
            r[k] = str(i + 1)
    return header, rows, k


def chunk_csv(header, rows):
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(header)
    w.writerows(rows)
    return buf.getvalue()


def run_chunk(name, table_csv, system, ssp_digest, ssp_bytes, bogie, extra):
    """On a worker: `bogie sweep` over one chunk; returns (name, pid, summary bytes)."""
    cache = pathlib.Path(tempfile.gettempdir()) / "bogie-sweep-ssp"
    args = list(system)
    if ssp_bytes is not None:
        cache.mkdir(exist_ok=True)
        ssp = cache / f"{ssp_digest}.ssp"
        if not ssp.exists():
            tmp = cache / f"{ssp_digest}.{os.getpid()}.tmp"
            tmp.write_bytes(ssp_bytes)
            os.replace(tmp, ssp)
        args = ["--ssp", str(ssp)]
    with tempfile.TemporaryDirectory(prefix=f"bogie-{name}-") as d:
        table = pathlib.Path(d) / "chunk.csv"
        table.write_text(table_csv)
        out = pathlib.Path(d) / "out"
        r = subprocess.run([bogie, "sweep", *args, "--scenarios", str(table), "--out", str(out), "--jobs", "1", "--quiet", *extra],
                           capture_output=True, text=True)
        if r.returncode != 0:
            raise RuntimeError(f"bogie sweep on {name} failed: {r.stderr.strip()}")
        return name, os.getpid(), (out / "summary.parquet").read_bytes()


def check(bogie, system, table, extra):
    """`bogie sweep --check`: the bad rows, one line each (empty list: all good)."""
    r = subprocess.run([bogie, "sweep", *system, "--scenarios", str(table), "--check", "--quiet", *extra], capture_output=True, text=True)
    if r.returncode != 0:
        return [l for l in r.stderr.splitlines() if l.strip()] or [f"bogie sweep --check failed ({r.returncode})"]
    return []


def done_runs(parts):
    """Run ids already in the part files."""
    import pyarrow.parquet as pq

    ids = set()
    for p in sorted(parts.glob("*.parquet")):
        ids.update(pq.read_table(p, columns=["run"]).column("run").to_pylist())
    return ids


def gather(parts, order, path):
    """All parts in one summary: each run once (the first part that has it), in table order."""
    import pyarrow as pa
    import pyarrow.compute as pc
    import pyarrow.parquet as pq

    tables = [pq.read_table(p) for p in sorted(parts.glob("*.parquet"))]
    if not tables:
        raise RuntimeError(f"no results in {parts}")
    t = pa.concat_tables(tables)
    runs = t.column("run").to_pylist()
    first = {}
    for i, r in enumerate(runs):
        first.setdefault(r, i)
    rank = {r: k for k, r in enumerate(order)}
    keep = sorted((i for r, i in first.items() if r in rank), key=lambda i: rank[runs[i]])
    t = t.take(pa.array(keep, type=pa.int64()))
    tmp = path.with_suffix(".parquet.tmp")
    pq.write_table(t, tmp)
    os.replace(tmp, path)
    return t


def run_sweep(client, table, out, bogie=None, ssp=None, chunk=None, extra=(), log=print, on_submit=None):
    """The sweep on `client`'s cluster; returns the summary (a pyarrow Table) and what
    was run: {chunk name: pid of the worker process that gave its part}."""
    bogie = bogie or default_bogie()
    system = ["--ssp", str(ssp)] if ssp else ["--in-process"]
    bad = check(bogie, system, table, list(extra))
    if bad:
        raise SystemExit("\n".join(bad) + f"\n{len(bad)} bad rows; nothing was run")
    header, rows, k = read_table(table)
    out = pathlib.Path(out)
    parts = out / "parts"
    parts.mkdir(parents=True, exist_ok=True)
    done = done_runs(parts)
    todo = [r for r in rows if r[k] not in done]
    nthreads = max(1, sum(client.nthreads().values()))
    size = chunk or max(1, min(32, math.ceil(len(todo) / (4 * nthreads))))
    chunks = {}
    for i in range(0, len(todo), size):
        c = todo[i:i + size]
        name = "chunk-" + hashlib.sha1("\n".join(r[k] for r in c).encode()).hexdigest()[:16]
        chunks[name] = chunk_csv(header, c)
    ssp_bytes = pathlib.Path(ssp).read_bytes() if ssp else None
    digest = hashlib.sha256(ssp_bytes).hexdigest()[:16] if ssp_bytes else None
    ssp_future = client.scatter(ssp_bytes, broadcast=True) if ssp_bytes else None
    from distributed import as_completed

    futures = [client.submit(run_chunk, n, text, system, digest, ssp_future, bogie, list(extra), key=f"bogie-{n}", retries=2, pure=False)
               for n, text in chunks.items()]
    if on_submit:
        on_submit(futures)
    t0 = time.time()
    ran = {}
    for i, f in enumerate(as_completed(futures), 1):
        name, pid, data = f.result()
        path = parts / f"{name}.parquet"
        if name not in ran and not path.exists():
            tmp = parts / f".{name}.tmp"
            tmp.write_bytes(data)
            os.replace(tmp, path)
        ran[name] = pid
        el = time.time() - t0
        log(f"\r{i}/{len(chunks)} chunks, {el:.0f} s elapsed, ETA {el / i * (len(chunks) - i):.0f} s", end="", flush=True)
    if chunks:
        log("")
    summary = gather(parts, [r[k] for r in rows], out / "summary.parquet")
    return summary, ran


def bench(table, repeats=1, workers=2):
    """For `bogie bench`: the in-process sweep of `table` on a LocalCluster of `workers`
    processes, timed from submission to the written summary (best of `repeats`; the
    cluster's start and a first task on each worker are not counted). Prints
    SECONDS<TAB>s."""
    from distributed import Client, LocalCluster

    with LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, protocol="tcp", host="127.0.0.1",
                      dashboard_address=None) as cluster, Client(cluster) as client:
        client.run(os.getpid)
        best = float("inf")
        for _ in range(repeats):
            with tempfile.TemporaryDirectory() as d:
                t0 = time.perf_counter()
                s, _ = run_sweep(client, table, d, log=lambda *a, **k: None)
                best = min(best, time.perf_counter() - t0)
                assert all(x == "ok" for x in s.column("status").to_pylist())
    print(f"SECONDS\t{best}")


def main(argv=None):
    ap = argparse.ArgumentParser(prog="python -m bogie_sweep", description=__doc__.split("\n\n")[0])
    ap.add_argument("--scheduler", help="address of a running scheduler, tcp://HOST:8786 (default: a LocalCluster here)")
    g = ap.add_mutually_exclusive_group(required=True)
    g.add_argument("--ssp", help="the SSP system (sent to the workers)")
    g.add_argument("--in-process", action="store_true", help="bogie study's monitoring system, in process")
    ap.add_argument("--scenarios", required=True, help="the scenario table (CSV)")
    ap.add_argument("--out", default="out/sweep", help="output folder: parts/, summary.parquet")
    ap.add_argument("--chunk", type=int, help="runs per task (default: about four tasks per worker thread, at most 32)")
    ap.add_argument("--workers", type=int, help="LocalCluster worker processes (default: the cores)")
    ap.add_argument("--bogie", help="the bogie binary on the workers (default: $BOGIE_BIN, target/release/bogie, bogie)")
    ap.add_argument("--output", action="append", default=[], help="a summary column, as bogie sweep --output")
    a = ap.parse_args(argv)
    from distributed import Client, LocalCluster

    extra = [x for o in a.output for x in ("--output", o)]
    if a.scheduler:
        client = Client(a.scheduler)
        client.upload_file(__file__)
        cluster = None
    else:
        cluster = LocalCluster(n_workers=a.workers or os.cpu_count(), threads_per_worker=1, processes=True, protocol="tcp",
                               host="127.0.0.1", dashboard_address=None)
        client = Client(cluster)
    try:
        t0 = time.time()
        summary, ran = run_sweep(client, a.scenarios, a.out, bogie=a.bogie, ssp=a.ssp, chunk=a.chunk, extra=extra,
                                 log=lambda *x, **k: print(*x, file=sys.stderr, **k))
        failed = sum(1 for s in summary.column("status").to_pylist() if s != "ok")
        print(f"bogie_sweep: {summary.num_rows} runs ({len(ran)} chunks run now, {failed} failed runs) in {time.time() - t0:.1f} s; "
              f"summary: {pathlib.Path(a.out) / 'summary.parquet'}")
    finally:
        client.close()
        if cluster:
            cluster.close()


if __name__ == "__main__":
    main()
