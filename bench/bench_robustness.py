"""Times of what the tests bound by counts only: mutated inputs through the native parsers, a sweep
of hundreds of entries, and giving up on a stalled or refusing mirror.

    python bench/bench_robustness.py [--inputs 2000] [--entries 300] [--data ../shared/data/cmu]

The tests check that these finish correctly (every mutated input gives a clean result or a
CoreParseError; the sweep does one pass per feature set; a stalled request is retried once); the
figures here say how long they take on this machine.
"""

from __future__ import annotations

import argparse
import contextlib
import http.server
import random
import statistics
import tempfile
import threading
import time
from pathlib import Path

import numpy as np

TOKENS = [b"nan", b"inf", b"-", b"1e999", b"{", b"}", b"\n", b"\r\n", b"\0", b"\xff", b"CHANNELS 6", b"root", b"#"]


def mutate(rng: random.Random, data: bytes) -> bytes:
    d = bytearray(data)
    for _ in range(rng.randint(1, 4)):
        i = rng.randrange(len(d) + 1)
        op = rng.randrange(5)
        if op == 0 and d:
            d[min(i, len(d) - 1)] ^= 1 << rng.randrange(8)
        elif op == 1:
            d[i:i] = bytes([rng.randrange(256)])
        elif op == 2:
            del d[i : i + rng.randint(1, 64)]
        elif op == 3:
            d[i : i + rng.randrange(5)] = rng.choice(TOKENS)
        else:
            j = rng.randrange(len(d) + 1)
            d[i:i] = d[j : j + rng.randint(1, 256)]
    return bytes(d)


def seeds(folder: Path, data: Path | None) -> list[tuple[str, bytes, list | None]]:
    from fmdistance.datasets.synthetic import write_demo_take
    from fmdistance.io.asf import parse_asf

    bvh = write_demo_take(folder / "walk.bvh", "walk", seed=0).read_bytes()
    amc = write_demo_take(folder / "01_01.amc", "walk", seed=0).read_bytes()
    layout = list(parse_asf((folder / "01.asf").read_bytes()).layout)
    out = [("bvh", bvh[:20_000][: bvh[:20_000].rfind(b"\n") + 1], None), ("amc", amc[:20_000], layout)]
    if data is not None and data.is_dir():
        for f in sorted(data.glob("bvh/*/*.bvh"))[:2]:
            raw = f.read_bytes()[:20_000]
            out.append(("bvh", raw[: raw.rfind(b"\n") + 1], None))
    return out


def bench_mutations(n: int, data: Path | None) -> None:
    from fmdistance import _core

    rng = random.Random(20240611)
    with tempfile.TemporaryDirectory() as tmp:
        pool = seeds(Path(tmp), data)
    times = []
    for i in range(n):
        fmt, seed, layout = pool[i % len(pool)]
        x = mutate(rng, seed)
        t = time.perf_counter()
        with contextlib.suppress(_core.CoreParseError):
            _core.read_bvh_bytes(x) if fmt == "bvh" else _core.read_amc_bytes(x, layout)
        times.append(time.perf_counter() - t)
    ms = np.array(times) * 1e3
    print(f"Mutated inputs through the native parsers: {n} inputs of up to 20 KB")
    print(f"  median {np.median(ms):.3f} ms, 99th percentile {np.percentile(ms, 99):.3f} ms, slowest {ms.max():.3f} ms")


def bench_sweep(entries: int) -> None:
    import fmdistance
    from fmdistance.analysis import sweep
    from fmdistance.datasets import synthetic
    from fmdistance.table import ProfileTable

    per = max(entries // len(synthetic.CLASSES), 1)
    kinds = [k for k in synthetic.CLASSES for _ in range(per)]
    ps = [fmdistance.profile(synthetic.make_motion(k, seed=i, seconds=2.0)) for i, k in enumerate(kinds)]
    table = ProfileTable.from_profiles(ps, labels=kinds)
    ts = []
    for _ in range(3):
        t = time.perf_counter()
        sweep(table)
        ts.append(time.perf_counter() - t)
    print(f"\nSweep of all 114 feature sets on {len(table)} generated entries: median {statistics.median(ts):.2f} s")


class _Stall(http.server.BaseHTTPRequestHandler):
    def do_GET(self):  # noqa: N802 - the http.server name
        time.sleep(1.0)
        with contextlib.suppress(OSError):
            self.send_response(404)
            self.end_headers()

    def log_message(self, *args):
        pass


def bench_download_timeouts() -> None:
    import socket

    from fmdistance.datasets import _download, download_cmu
    from fmdistance.errors import FMDistanceError

    _download._BACKOFF_S = 0.0  # the pause between retries is policy, not what is measured here
    srv = http.server.ThreadingHTTPServer(("127.0.0.1", 0), _Stall)
    threading.Thread(target=srv.serve_forever, daemon=True).start()
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        refused = s.getsockname()[1]
    print("\nGiving up on a mirror (retries=1, timeout=0.3 s):")
    for what, mirror in (("stalls 1 s per request", f"http://127.0.0.1:{srv.server_address[1]}/subjects"),
                         ("refuses connections", f"http://127.0.0.1:{refused}/subjects")):  # fmt: skip
        with tempfile.TemporaryDirectory() as tmp:
            t = time.perf_counter()
            with contextlib.suppress(FMDistanceError):
                download_cmu(["07_01"], Path(tmp) / "cmu", mirror=mirror, retries=1, timeout=0.3)
            print(f"  a mirror that {what}: {time.perf_counter() - t:.2f} s")
    srv.shutdown()


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--inputs", type=int, default=2000)
    ap.add_argument("--entries", type=int, default=300)
    ap.add_argument("--data", type=Path, default=Path(__file__).resolve().parents[2] / "shared" / "data" / "cmu")
    args = ap.parse_args()
    bench_mutations(args.inputs, args.data)
    bench_sweep(args.entries)
    bench_download_timeouts()


if __name__ == "__main__":
    main()
