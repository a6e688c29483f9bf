"""Benchmark: where the test suite's CPU and wall time go (docs/architecture.md "Tests").

Runs the README's test command (scripts/test, or the command after ``--``) and samples every process of the
machine twice a second from /proc: each process's CPU is charged to the test module its pytest worker was
running (through benchmarks/suite_cpu_plugin.py and the worker's PYTEST_XDIST_WORKER, which every process a
test starts inherits) and to a kind (service, trial worker, Chromium renderer ...). Prints the wall time, the
machine's CPU against its capacity (cores x wall time: the baseline of this run), the CPU by kind and by
module, and each worker's last modules (a long module that starts last runs alone at the end).

    .venv/bin/python benchmarks/suite_cpu.py                 # scripts/test, as CI runs it
    .venv/bin/python benchmarks/suite_cpu.py -- scripts/test -m "not integration"

Linux only (/proc). Run it on a quiet machine: another job's CPU shows as "not the suite's".
"""

from __future__ import annotations

import argparse
import collections
import json
import os
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
TICK_S = os.sysconf("SC_CLK_TCK")
SETUP = "(set-up, collection, between modules)"


# (words any of which in a command line make the kind, the kind), first match wins
KINDS = [(("service_launcher", "server.cli serve", "tankside serve"), "service"),
         (("multiprocessing.forkserver",), "fork server and trial workers"),
         (("multiprocessing.spawn",), "spawned (re-tracks, Dask)"),
         (("exec(eval(sys.stdin",), "pytest worker"),
         (("server.cli", "controller.cli", "/tankside "), "command"),
         (("schemathesis",), "Schemathesis"),
         (("pytest",), "pytest")]


def process_kind(cmdline: str, name: str) -> str:
    """What a process is, from its command line (the groups of the table)."""
    if "chrom" in name:
        return "Chromium " + (cmdline.split("--type=")[1].split()[0] if "--type=" in cmdline else "browser")
    for words, kind in KINDS:
        if any(w in cmdline for w in words):
            return kind
    return name


class Sampler(threading.Thread):
    def __init__(self, out: Path, own_pid: int) -> None:
        super().__init__(daemon=True)
        self.out = out
        self.own_pid = own_pid
        self.stop = threading.Event()
        self.last: dict[tuple[int, str], float] = {}
        self.worker_of_pid: dict[tuple[int, str], str | None] = {}
        self.worker_pids: dict[int, str] = {}  # each pytest worker's own process (benchmarks/suite_cpu_plugin.py)
        self.by_module: collections.Counter = collections.Counter()
        self.by_kind: collections.Counter = collections.Counter()
        self.count_kind: collections.Counter = collections.Counter()
        self.kind_of: dict[tuple[int, str], str] = {}
        self.by_module_kind: collections.Counter = collections.Counter()  # (module, kind)
        self.by_command: collections.Counter = collections.Counter()  # (kind, command line), CPU
        self.cmd_of: dict[tuple[int, str], str] = {}
        self.other = 0.0  # CPU of processes not under the command (another job, the kernel)

    @staticmethod
    def _stat(pid: str):
        text = Path(f"/proc/{pid}/stat").read_text()
        rest = text[text.rindex(")") + 2:].split()
        return text[text.index("(") + 1:text.rindex(")")], int(rest[1]), (int(rest[11]) + int(rest[12])) / TICK_S, rest[19]

    def _worker(self, pid: int, procs: dict, depth: int = 0) -> str | None:
        if pid not in procs or depth > 15:
            return None
        if pid in self.worker_pids:
            return self.worker_pids[pid]
        key = (pid, procs[pid][3])
        if key in self.worker_of_pid:
            return self.worker_of_pid[key]
        found = None
        if pid == self.own_pid:
            found = "main"
        else:
            try:
                for item in Path(f"/proc/{pid}/environ").read_bytes().split(b"\0"):
                    if item.startswith(b"PYTEST_XDIST_WORKER="):
                        found = item.split(b"=", 1)[1].decode()
            except OSError:
                pass
            if found is None:
                found = self._worker(procs[pid][1], procs, depth + 1)
        self.worker_of_pid[key] = found
        return found

    def run(self) -> None:
        first = True
        while not self.stop.is_set():
            current = {}
            for f in self.out.glob("current-*"):
                try:
                    current[f.name.removeprefix("current-")] = f.read_text()
                except OSError:
                    pass
            for f in self.out.glob("pid-*"):
                try:
                    self.worker_pids[int(f.read_text())] = f.name.removeprefix("pid-")
                except (OSError, ValueError):
                    pass
            procs = {}
            for pid in os.listdir("/proc"):
                if pid.isdigit():
                    try:
                        procs[int(pid)] = self._stat(pid)
                    except (OSError, ValueError, IndexError):
                        pass
            for pid, (name, _ppid, cpu, start) in procs.items():
                key = (pid, start)
                delta = cpu - self.last.get(key, cpu if first else 0.0)
                self.last[key] = cpu
                if delta <= 0:
                    continue
                worker = self._worker(pid, procs)
                if worker is None:
                    self.other += delta
                    continue
                if key not in self.kind_of:
                    try:
                        cmd = Path(f"/proc/{pid}/cmdline").read_bytes().replace(b"\0", b" ").decode(errors="replace")
                    except OSError:
                        cmd = name
                    self.kind_of[key] = process_kind(cmd, name)
                    self.cmd_of[key] = " ".join(cmd.split())[:150]
                    self.count_kind[self.kind_of[key]] += 1
                kind = self.kind_of[key]
                module = current.get(worker, SETUP)
                self.by_kind[kind] += delta
                self.by_module[module] += delta
                self.by_module_kind[module, kind] += delta
                self.by_command[kind, self.cmd_of[key]] += delta
            first = False
            self.stop.wait(0.5)


def machine_cpu_s() -> float:
    fields = Path("/proc/stat").read_text().split("\n", 1)[0].split()[1:]
    busy = sum(int(v) for i, v in enumerate(fields[:8]) if i not in (3, 4))  # not idle, not iowait
    return busy / TICK_S


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--top", type=int, default=25, help="modules to list")
    ap.add_argument("command", nargs="*", help="the command (after --); default scripts/test")
    args = ap.parse_args()
    command = args.command or [str(ROOT / "scripts" / "test")]
    out = Path(tempfile.mkdtemp(prefix="tankside-suite-cpu-"))
    env = dict(os.environ, TANKSIDE_SUITE_CPU_DIR=str(out),
               PYTHONPATH=os.pathsep.join(p for p in [str(ROOT / "benchmarks"), os.environ.get("PYTHONPATH", "")] if p),
               PYTEST_ADDOPTS=(os.environ.get("PYTEST_ADDOPTS", "") + " -p suite_cpu_plugin").strip())
    sampler = Sampler(out, os.getpid())
    sampler.start()
    cpu0, wall0 = machine_cpu_s(), time.monotonic()
    rc = subprocess.call(command, cwd=ROOT, env=env)
    wall, cpu = time.monotonic() - wall0, machine_cpu_s() - cpu0
    sampler.stop.set()
    sampler.join(5)
    cores = os.cpu_count() or 1
    ours = sum(sampler.by_kind.values())
    print(f"\n{' '.join(command)}: exit {rc}, wall {wall:.0f} s ({wall / 60:.1f} min)")
    print(f"machine CPU {cpu:.0f} s of a capacity of {cores} x {wall:.0f} s = {cores * wall:.0f} s "
          f"({cpu / (cores * wall):.0%} busy); the suite's processes {ours:.0f} s, not the suite's {sampler.other:.0f} s")
    print(f"\n{'CPU s':>7} {'procs':>6}  kind")
    for kind, s in sampler.by_kind.most_common():
        print(f"{s:7.1f} {sampler.count_kind[kind]:6d}  {kind}")
    print(f"\n{'CPU s':>7}  module (with every process it started)")
    for module, s in sampler.by_module.most_common(args.top):
        print(f"{s:7.1f}  {module}")
    print(f"\n{'CPU s':>7}  kind, in {SETUP}")
    for (module, kind), s in sampler.by_module_kind.most_common():
        if module == SETUP and s >= 1.0:
            print(f"{s:7.1f}  {kind}")
    print(f"\n{'CPU s':>7}  the processes with the most CPU (kind: command line)")
    for (kind, cmd), s in sampler.by_command.most_common(args.top):
        print(f"{s:7.1f}  {kind}: {cmd}")
    spans = []
    for f in out.glob("spans-*.json"):
        worker = f.stem.removeprefix("spans-")
        spans += [(a, b, worker, m) for m, (a, b) in json.loads(f.read_text()).items()]
    if spans:
        t0 = min(s[0] for s in spans)
        print("\nworkers: when each ended, and its last three modules (start-end, s from the first test)")
        for worker in sorted({s[2] for s in spans}):
            mine = sorted(s for s in spans if s[2] == worker)
            last = ", ".join(f"{Path(m).name} {a - t0:.0f}-{b - t0:.0f}" for a, b, _, m in mine[-3:])
            print(f"  {worker}: {max(s[1] for s in mine) - t0:5.0f} s   {last}")
    return rc


if __name__ == "__main__":
    sys.exit(main())
