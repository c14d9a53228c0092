"""Adversarial probes of issue 8, rerun: bad inputs, kill -9 during indexing, concurrent runs, Ctrl-C,
an emptied root and a hostile HTTP server on 127.0.0.1. Prints counts of inputs tried, clear errors,
hangs, crashes and data-loss events. It asserts nothing: the tests do; this says how it went.

Run: PYTHONPATH=python python bench/probe_reliability.py [--kills N]
"""

from __future__ import annotations

import argparse
import gzip
import json
import os
import queue
import random
import shutil
import signal
import subprocess
import sys
import tempfile
import threading
import time
from collections import Counter
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from pathlib import Path

import fmdistance
from fmdistance.datasets import synthetic

SRC = str(Path(fmdistance.__file__).resolve().parents[1])
ENV = os.environ | {"PYTHONPATH": SRC + os.pathsep + os.environ.get("PYTHONPATH", "")}
HANG_S = 30.0

READER = """
import json, sys
import fmdistance
from fmdistance.errors import FMDistanceError
for line in sys.stdin:
    path = line.rstrip("\\n")
    print("start", flush=True)
    out = {}
    for name, fn in (("read", fmdistance.read), ("profile", fmdistance.profile)):
        try:
            fn(path)
            out[name] = "ok"
        except FMDistanceError as e:
            named = path in str(e) or path.split("/")[-1] in str(e) or ".asf" in str(e)  # the file, or its ASF
            out[name] = "clear" if str(e) and named else "unclear"
        except Exception as e:
            out[name] = "crash " + type(e).__name__
    print("done " + json.dumps(out), flush=True)
"""


# ---------------------------------------------------------------- inputs


def bad_inputs(d: Path) -> list[Path]:
    """About 150 hostile files: special files, line endings, absurd values, broken structure, mutations."""
    base_bvh = synthetic.write_demo_take(d / "base" / "walk.bvh", "walk", seed=0).read_bytes()
    amc_dir = d / "base"
    base_amc = synthetic.write_demo_take(amc_dir / "02_01.amc", "run", seed=1).read_bytes()
    asf = (amc_dir / "02.asf").read_bytes()
    out: list[Path] = []
    n = 0

    def add(data: bytes, fmt: str) -> None:
        nonlocal n
        n += 1
        folder = d / f"in{n:03d}"
        folder.mkdir()
        if fmt == "amc":
            (folder / "02.asf").write_bytes(asf)
        p = folder / (f"02_{n:02d}.amc" if fmt == "amc" else f"x{n}.bvh")
        p.write_bytes(data)
        out.append(p)

    def special(name: str, make) -> None:
        nonlocal n
        n += 1
        folder = d / f"in{n:03d}"
        folder.mkdir()
        make(folder / name)
        out.append(folder / name)

    special("fifo.bvh", os.mkfifo)
    special("fifo.amc", os.mkfifo)
    special("zero.bvh", lambda p: p.symlink_to("/dev/zero"))
    special("urandom.amc", lambda p: p.symlink_to("/dev/urandom"))
    special("dangling.bvh", lambda p: p.symlink_to(p.parent / "nowhere"))
    special("folder.bvh", os.mkdir)
    fifo_asf = d / "fifoasf"
    fifo_asf.mkdir()
    os.mkfifo(fifo_asf / "02.asf")
    (fifo_asf / "02_01.amc").write_bytes(base_amc)
    out.append(fifo_asf / "02_01.amc")
    lines = base_bvh.split(b"\n")
    ft = next(i for i, s in enumerate(lines) if s.startswith(b"Frame Time"))
    for end in (b"\r", b"\r\n"):
        add(base_bvh.replace(b"\n", end), "bvh")
        add(base_amc.replace(b"\n", end), "amc")
    for data in (b"", b"   \n\n", bytes(range(256)) * 40, b"\0" * 5000, b"\xff\xfe" + "HIERARCHY".encode("utf-16-le")):
        add(data, "bvh")
        add(data, "amc")
    for v in (b"0", b"-1", b"1e308", b"1e-320", b"nan", b"inf", b"1e-6", b"7200", b"abc", b""):
        ls = list(lines)
        ls[ft] = b"Frame Time: " + v
        add(b"\n".join(ls), "bvh")
    for v in (b"-3", b"1e18", b"x", b"999999999"):
        add(base_bvh.replace(b"Frames: ", b"Frames: " + v + b" #", 1), "bvh")
    for v in (b"1e308", b"-1e308", b"nan", b"inf", b"1e16", b"1e", b"--1", b"0x10"):
        ls = list(lines)
        ls[ft + 3] = v + ls[ft + 3][ls[ft + 3].index(b" ") :]
        add(b"\n".join(ls), "bvh")
        al = base_amc.split(b"\n")
        i = next(k for k, s in enumerate(al) if s.startswith(b"lfemur"))
        al[i] = b"lfemur " + v + b" 0 0"
        add(b"\n".join(al), "amc")
    add(base_bvh.replace(b"ROOT root", b"ROOT " + b"n" * 2_000_000, 1), "bvh")
    add(b"HIERARCHY\nROOT r\n{\n" + b"x" * (70 << 20), "bvh")
    add(base_bvh.replace(b"CHANNELS 3", b"CHANNELS 7", 1), "bvh")
    add(base_bvh.replace(b"Xrotation", b"Wrotation", 1), "bvh")
    add(base_bvh.replace(b"JOINT lhipjoint", b"JOINT root", 1), "bvh")
    add(b"HIERARCHY\n" + b"ROOT r\n{\n" + b"JOINT j\n{\n" * 300, "bvh")
    add(base_bvh.replace(b"}\nMOTION", b"MOTION", 1), "bvh")
    add(base_amc.replace(b"lfemur", b"nosuchbone", 1), "amc")
    add(base_amc.replace(b"\n2\n", b"\n3\n", 1), "amc")
    add(base_amc.replace(b"\nroot ", b"\nroot 1 ", 1), "amc")
    wide = ["HIERARCHY", "ROOT r", "{", "OFFSET 0 0 0", "CHANNELS 3 Xrotation Yrotation Zrotation"]
    for i in range(100_000):
        wide += [f"JOINT j{i}", "{", "OFFSET 0 1 0", "CHANNELS 1 Xrotation", "}"]
    wide += ["}", "MOTION", "Frames: 6", "Frame Time: 0.01"] + [" ".join(["0.5"] * 100_003)] * 6
    add(("\n".join(wide) + "\n").encode(), "bvh")
    rng = random.Random(8)
    tokens = [b"nan", b"1e999", b"\r", b"\n", b"\x00", b"\xff", b"{", b"}", b"MOTION", b"JOINT x", b"1e308"]
    while len(out) < 153:
        fmt = rng.choice(["bvh", "amc"])
        data = bytearray(base_bvh if fmt == "bvh" else base_amc)
        for _ in range(rng.randint(1, 4)):
            i = rng.randrange(len(data))
            op = rng.randrange(3)
            if op == 0:
                data[i] ^= 1 << rng.randrange(8)
            elif op == 1:
                data[i:i] = rng.choice(tokens)
            else:
                del data[i : i + rng.randint(1, 200)]
        add(bytes(data), fmt)
    return out


class _Child:
    """The reader child, its output lines read by a thread into a queue (select on a buffered pipe lies)."""

    def __init__(self) -> None:
        self.proc = subprocess.Popen([sys.executable, "-c", READER], stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                                     stderr=subprocess.DEVNULL, text=True, env=ENV)  # fmt: skip
        self.lines: queue.Queue = queue.Queue()
        threading.Thread(target=self._pump, daemon=True).start()

    def _pump(self) -> None:
        for line in self.proc.stdout:
            self.lines.put(line)
        self.lines.put(None)

    def ask(self, path: Path) -> dict | None:
        self.proc.stdin.write(str(path) + "\n")
        self.proc.stdin.flush()
        deadline = time.monotonic() + HANG_S
        while True:
            try:
                line = self.lines.get(timeout=max(deadline - time.monotonic(), 0.001))
            except queue.Empty:
                return None
            if line is None:
                return None
            if line.startswith("done "):
                return json.loads(line[5:])

    def close(self) -> None:
        if self.proc.poll() is None:
            self.proc.kill()
        self.proc.wait()


def probe_readers(inputs: list[Path]) -> Counter:
    counts: Counter = Counter()
    child = None
    for path in inputs:
        if child is None:
            child = _Child()
        result = child.ask(path)
        counts["inputs"] += 1
        if result is None:
            counts["hang" if child.proc.poll() is None else "crash (process died)"] += 1
            print(f"  (no answer for {path} within {HANG_S:g} s)", flush=True)
            child.close()
            child = None
            continue
        for call, outcome in result.items():
            counts[f"{call}: {outcome}"] += 1
            if outcome not in ("ok", "clear"):
                print(f"  ({call} of {path}: {outcome})", flush=True)
    if child is not None:
        child.close()
    return counts


# ---------------------------------------------------------------- the library


def fmd(*args: str, timeout: float = 300) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "fmdistance", *args], capture_output=True, text=True, env=ENV,
                          timeout=timeout, stdin=subprocess.DEVNULL)  # fmt: skip


def names(lib: Path) -> set[str] | None:
    from fmdistance.library import Library

    try:
        return set(Library.open(lib).entries["path"])
    except Exception:
        return None


def probe_library(d: Path, inputs_dir: Path, kills: int) -> Counter:
    c: Counter = Counter()
    takes = d / "takes"
    synthetic.write_demo_library(takes, per_class=8)
    lib = d / "lib.fmd"
    r = fmd("index", str(takes), "-o", str(lib), "--no-progress")
    c["index runs"] += 1
    before = names(lib)
    # the hostile tree in one run
    try:
        r = fmd("index", str(inputs_dir), "-o", str(d / "hostile.fmd"), "--no-progress", timeout=600)
        c["index runs"] += 1
        c["crashes"] += "Traceback" in r.stderr
        if "Traceback" in r.stderr:
            print(r.stderr[-3000:])
        c["clear ends"] += r.returncode in (0, 1) and "Traceback" not in r.stderr
    except subprocess.TimeoutExpired:
        c["hangs"] += 1
    # kill -9 at random moments of runs that re-read everything
    rng = random.Random(9)
    for i in range(kills):
        p = subprocess.Popen([sys.executable, "-m", "fmdistance", "index", str(takes), "-o", str(lib), "--rebuild",
                              "--no-progress", "--skip-frames", str(i % 3)], env=ENV, stdout=subprocess.DEVNULL,
                             stderr=subprocess.DEVNULL)  # fmt: skip
        time.sleep(rng.uniform(0.3, 3.0))
        p.send_signal(signal.SIGKILL)
        p.wait()
        c["kill -9"] += 1
        now = names(lib)
        if now is None or now != before:
            c["data-loss events"] += 1
    r = fmd("index", str(takes), "-o", str(lib), "--no-progress")
    c["index runs"] += 1
    c["data-loss events"] += names(lib) != before or "Traceback" in r.stderr
    c["stale temporaries left after the next run"] += len(list(d.glob(".lib.fmd.*.tmp")))
    # concurrent runs: A (--rebuild) and B (incremental, new files)
    a = subprocess.Popen([sys.executable, "-m", "fmdistance", "index", str(takes), "-o", str(lib), "--rebuild",
                          "--no-progress", "--jobs", "1"], env=ENV, stdout=subprocess.DEVNULL,
                         stderr=subprocess.DEVNULL)  # fmt: skip
    time.sleep(1.0)
    new = takes / "new"
    new.mkdir()
    for j, f in enumerate(sorted(takes.rglob("*.bvh"))[:10]):
        shutil.copy(f, new / f"added_{j}.bvh")
    b = fmd("index", str(takes), "-o", str(lib), "--no-progress")
    a.wait()
    c["concurrent runs"] += 2
    got = names(lib) or set()
    c["data-loss events"] += sum(str(new / f"added_{j}.bvh") not in got for j in range(10)) > 0
    c["crashes"] += "Traceback" in b.stderr
    # an emptied root
    before = names(lib)
    moved = d / "moved"
    takes.rename(moved)
    takes.mkdir()
    r = fmd("index", str(takes), "-o", str(lib), "--no-progress")
    c["emptied-root runs"] += 1
    c["data-loss events"] += names(lib) != before
    c["clear ends"] += r.returncode == 1 and "refusing to remove" in r.stderr
    takes.rmdir()
    moved.rename(takes)
    # Ctrl-C while reading
    p = subprocess.Popen([sys.executable, "-m", "fmdistance", "index", str(takes), "-o", str(lib), "--rebuild",
                          "--no-progress", "--skip-frames", "2"], env=ENV, stdout=subprocess.PIPE,
                         stderr=subprocess.PIPE, text=True)  # fmt: skip
    time.sleep(1.5)
    p.send_signal(signal.SIGINT)
    try:
        _out, err = p.communicate(timeout=HANG_S)
        c["ctrl-c"] += 1
        c["crashes"] += "Traceback" in err
        if "Traceback" in err or p.returncode != 130:
            print(f"  (Ctrl-C: exit {p.returncode}) {err[-2000:]}")
        c["data-loss events"] += names(lib) != before
    except subprocess.TimeoutExpired:
        c["hangs"] += 1
        p.kill()
    return c


# ---------------------------------------------------------------- the downloader


class Hostile(BaseHTTPRequestHandler):
    protocol_version = "HTTP/1.1"

    def log_message(self, *a) -> None:
        pass

    def do_GET(self) -> None:
        mode = self.server.mode
        body = b"# asf\n" * 200
        try:
            if mode == "trickle":
                self.send_response(200)
                self.send_header("Content-Length", str(len(body)))
                self.end_headers()
                for b in body:
                    self.wfile.write(bytes([b]))
                    self.wfile.flush()
                    time.sleep(0.2)
            elif mode == "slow_headers":
                self.wfile.write(b"HTTP/1.1 200 OK\r\n")
                for _ in range(1000):
                    self.wfile.write(b"X")
                    self.wfile.flush()
                    time.sleep(0.2)
            elif mode == "endless":
                self.wfile.write(b"HTTP/1.1 200 OK\r\nConnection: close\r\n\r\n")
                chunk = b"0" * 65536
                for _ in range(2000):  # 128 MB, no length
                    self.wfile.write(chunk)
            elif mode == "gzip":
                z = gzip.compress(body)
                self.send_response(200)
                self.send_header("Content-Encoding", "gzip")
                self.send_header("Content-Length", str(len(z)))
                self.end_headers()
                self.wfile.write(z)
            elif mode == "ftp":
                self.send_response(302)
                self.send_header("Location", "ftp://127.0.0.1/x")
                self.send_header("Content-Length", "0")
                self.end_headers()
            else:
                self.send_response(200)
                self.send_header("Content-Length", str(len(body)))
                self.end_headers()
                self.wfile.write(body)
        except OSError:
            pass


def probe_downloader(d: Path) -> Counter:
    c: Counter = Counter()
    srv = ThreadingHTTPServer(("127.0.0.1", 0), Hostile)
    srv.daemon_threads = True
    threading.Thread(target=srv.serve_forever, daemon=True).start()
    url = f"http://127.0.0.1:{srv.server_address[1]}"
    outside = d / "outside"
    outside.mkdir(parents=True)
    (outside / "victim").write_text("precious")
    for mode in ("trickle", "slow_headers", "endless", "gzip", "ftp", "link_part", "link_folder", "plain"):
        srv.mode = "plain" if mode.startswith("link") else mode
        dest = d / f"dest_{mode}"
        dest.mkdir()
        if mode == "link_part":
            (dest / "07").mkdir()
            (dest / "07" / "07.asf.part").symlink_to(outside / "victim")
        if mode == "link_folder":
            (dest / "07").symlink_to(outside, target_is_directory=True)
        c["downloads"] += 1
        try:
            r = fmd("datasets", "cmu", "--trials", "07_01", "--dest", str(dest), "--mirror", url, "--timeout", "2",
                    "--retries", "1", "--no-progress", timeout=300)  # fmt: skip
            c["crashes"] += "Traceback" in r.stderr
            c["clear ends"] += "Traceback" not in r.stderr and (r.returncode == 0 or "failed" in r.stdout
                                                                or "error" in r.stderr)  # fmt: skip
        except subprocess.TimeoutExpired:
            c["hangs"] += 1
        if (outside / "victim").read_text() != "precious" or sorted(p.name for p in outside.iterdir()) != ["victim"]:
            c["writes outside --dest"] += 1
        if mode in ("endless", "gzip") and any(p.suffix == ".asf" for p in dest.rglob("*")):
            c["bad bodies stored"] += 1
    srv.shutdown()
    return c


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--kills", type=int, default=33)
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        d = Path(tmp)
        t = time.perf_counter()
        inputs_dir = d / "inputs"
        inputs_dir.mkdir()
        inputs = bad_inputs(inputs_dir)
        readers = probe_readers(inputs)
        print("readers (read and profile of each input, in a child with a 30 s hang bound):")
        for k, v in sorted(readers.items()):
            print(f"  {k:<40} {v}")
        lib = probe_library(d / "lib", inputs_dir, args.kills)
        print("library (index runs, kill -9, concurrent runs, an emptied root, Ctrl-C):")
        for k, v in sorted(lib.items()):
            print(f"  {k:<40} {v}")
        dl = probe_downloader(d / "dl")
        print("downloader (hostile server on 127.0.0.1):")
        for k, v in sorted(dl.items()):
            print(f"  {k:<40} {v}")
        print(f"({time.perf_counter() - t:.0f} s)")


if __name__ == "__main__":
    (Path(tempfile.gettempdir())).mkdir(exist_ok=True)
    main()
