"""Child processes: started in a session of their own with their output in a log, waited for
by their ready line, and stopped with SIGINT, then SIGTERM, then SIGKILL, each with a bounded
wait.

A command that runs to its end (a CLI tool in a test) runs through :func:`run`. The tools that
start a process that runs until it is told to stop use :class:`Child`
(``closed_loop``, the benchmarks, the console's recording), and so do the tests' ``RosGraph``;
``scripts/start_graph.sh`` stops its graph with :func:`stop` (``python -m
emg_ankle_control.processes NAME=PID ... [--then NAME=PID ...]``). A node stops on SIGINT
(``vsem_driver.ros.runtime.run_node``); SIGTERM ends a process that ignores SIGINT (one started as a
background job of a non-interactive shell, before it installs its handler); SIGKILL ends a
process that hangs. Each escalation is reported on stderr as one line naming the process.

The exit of a process that is not a child of this one (the graph's nodes are the script's) is
seen through a pidfd (Linux >= 5.3), which becomes readable once the process has ended, reaped
or not; ``selectors`` waits for several at once.
"""
from __future__ import annotations

import argparse
import os
import selectors
import signal
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Mapping, Sequence

#: The signals of a stop, in order.
STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGKILL)
#: s waited after each of STOP_SIGNALS: a node stops on SIGINT in well under a second (the
#: whole graph of ``start_graph.sh --sim`` in 0.6-1.7 s on two loaded cores, measured)
STOP_WAITS_S = (10.0, 5.0, 5.0)
#: s after each signal to ``scripts/start_graph.sh``: its own stop takes three steps (nodes,
#: simulator, bus) of at most sum(STOP_WAITS_S) each
GRAPH_STOP_WAITS_S = (3 * sum(STOP_WAITS_S), 5.0, 5.0)
#: s what is left of a process group once its leader has ended is given before SIGKILL (the log
#: pipes of start_graph.sh end once their node's output closes)
GROUP_GRACE_S = 1.0
READY_POLL_S = 0.05
#: s after each of STOP_SIGNALS to a process :func:`run` gave up on (it is past its timeout)
RUN_STOP_WAITS_S = (2.0, 2.0, 5.0)


class ProcessError(RuntimeError):
    """A child that ended before its ready line, or did not print it in time; the message names
    the child and its log."""


def _report(line: str) -> None:
    print(line, file=sys.stderr, flush=True)


def _signal(pid: int, sig: int, group: bool) -> None:
    try:
        (os.killpg if group else os.kill)(pid, sig)
    except ProcessLookupError:
        pass


def _pidfd(pid: int) -> int | None:
    try:
        return os.pidfd_open(pid)
    except ProcessLookupError:
        return None


def group_members(pgid: int) -> list[int]:
    """The processes of the process group ``pgid`` that have not ended (zombies excluded)."""
    members = []
    for entry in Path('/proc').iterdir():
        if not entry.name.isdigit():
            continue
        try:
            # /proc/PID/stat: "pid (comm) state ppid pgrp ...", comm may hold spaces
            fields = (entry / 'stat').read_text().rpartition(')')[2].split()
        except OSError:
            continue
        if int(fields[2]) == pgid and fields[0] not in 'ZX':
            members.append(int(entry.name))
    return members


def stop(processes: Mapping[str, int], waits: Sequence[float] = STOP_WAITS_S,
         group: bool = False, report: Callable[[str], None] = _report,
         first: signal.Signals = signal.SIGINT) -> dict[str, int]:
    """Stop ``processes`` (name -> pid) together: SIGINT to each, and to each still running
    after ``waits[0]`` s SIGTERM, after ``waits[1]`` s more SIGKILL (``waits[2]``: the longest
    wait for its end). ``group``: each pid leads a process group (``start_new_session``), and
    every signal goes to the whole group. ``first``: the signal of STOP_SIGNALS to start with
    (a test of how a process stops on SIGTERM).

    Returns name -> the signal each ended on (0: it had ended already). A process still there
    ``waits[2]`` s after SIGKILL (uninterruptible in the kernel) is reported and left.
    """
    ended: dict[str, int] = {}
    fds: dict[str, int] = {}
    with selectors.DefaultSelector() as selector:
        for name, pid in processes.items():
            fd = _pidfd(pid)
            if fd is None:
                ended[name] = 0
            else:
                fds[name] = fd
                selector.register(fd, selectors.EVENT_READ, name)

        def wait(timeout: float, sig: int) -> None:
            """Until every process has ended or ``timeout`` s; those that end ended on ``sig``."""
            deadline = time.monotonic() + timeout
            while selector.get_map():
                for key, _ in selector.select(max(0.0, deadline - time.monotonic())):
                    selector.unregister(key.fd)
                    ended[key.data] = sig
                if time.monotonic() >= deadline:
                    return

        try:
            wait(0.0, 0)
            previous = None
            steps = list(zip(STOP_SIGNALS, waits))[STOP_SIGNALS.index(first):]
            for sig, timeout in steps:
                running = [key.data for key in selector.get_map().values()]
                if not running:
                    break
                for name in running:
                    if previous is not None:
                        report(f'{name} did not stop within {previous[1]:g} s of '
                               f'{previous[0].name}: {sig.name}')
                    _signal(processes[name], sig, group)
                wait(timeout, sig)
                previous = sig, timeout
            for key in selector.get_map().values():
                report(f'{key.data} did not end within {waits[-1]:g} s of SIGKILL')
        finally:
            for fd in fds.values():
                os.close(fd)
    return ended


def stop_group_rest(name: str, pgid: int, report: Callable[[str], None] = _report,
                    grace: float = GROUP_GRACE_S) -> None:
    """What is left of process group ``pgid`` once its leader has ended: ``grace`` s to end by
    itself, then SIGKILL (reported)."""
    deadline = time.monotonic() + grace
    while group_members(pgid) and time.monotonic() < deadline:
        time.sleep(READY_POLL_S)
    left = group_members(pgid)
    if left:
        report(f'{name}: {len(left)} process(es) of its group left after it ended: SIGKILL')
        _signal(pgid, signal.SIGKILL, True)


def run(argv: Sequence[str], *, timeout: float, input: str | bytes | None = None,
        check: bool = False, capture_output: bool = False,
        **popen) -> subprocess.CompletedProcess:
    """Run ``argv`` to its end, as :func:`subprocess.run` does, in a session of its own with
    stdin from /dev/null (or ``input``). Past ``timeout`` s it and every process it started are
    stopped (:func:`stop` on its process group, :data:`RUN_STOP_WAITS_S`) before
    ``subprocess.TimeoutExpired`` is raised: a hung tool leaves nothing behind."""
    if capture_output:
        popen.update(stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    popen.setdefault('stdin', subprocess.DEVNULL if input is None else subprocess.PIPE)
    argv = [str(arg) for arg in argv]
    with subprocess.Popen(argv, start_new_session=True, **popen) as process:
        try:
            stdout, stderr = process.communicate(input, timeout=timeout)
        except subprocess.TimeoutExpired:
            stop({Path(argv[0]).name: process.pid}, RUN_STOP_WAITS_S, group=True)
            process.communicate()
            raise
        status = process.poll()
    if check and status:
        raise subprocess.CalledProcessError(status, argv, stdout, stderr)
    return subprocess.CompletedProcess(argv, status, stdout, stderr)


@dataclass
class Child:
    """A child process in a session (and process group) of its own, its output in ``log``."""

    name: str
    process: subprocess.Popen
    log: Path | None
    #: the signal of STOP_SIGNALS that the last :meth:`stop` ended it on (0: it had ended before)
    ended_on: int = 0

    @classmethod
    def start(cls, name: str, argv: Sequence[str], log: Path | None, env: Mapping | None = None,
              **popen) -> Child:
        """Start ``argv`` with stdin from /dev/null and stdout and stderr into ``log`` (None:
        stdout to /dev/null, stderr as given in ``popen``, else inherited)."""
        if log is None:
            process = subprocess.Popen(list(argv), env=env, stdin=subprocess.DEVNULL,
                                       stdout=subprocess.DEVNULL, start_new_session=True,
                                       **popen)
        else:
            log.parent.mkdir(parents=True, exist_ok=True)
            with open(log, 'w') as stream:
                process = subprocess.Popen(list(argv), env=env, stdin=subprocess.DEVNULL,
                                           stdout=stream, stderr=subprocess.STDOUT,
                                           start_new_session=True, **popen)
        return cls(name, process, log)

    @property
    def pid(self) -> int:
        return self.process.pid

    @property
    def returncode(self) -> int | None:
        return self.process.poll()

    def running(self) -> bool:
        return self.process.poll() is None

    def text(self) -> str:
        """What the child has written to its log so far."""
        if self.log is None or not self.log.exists():
            return ''
        return self.log.read_text(errors='replace')

    def wait_ready(self, ready: str | Callable[[str], bool], timeout: float,
                   what: str | None = None,
                   tick: Callable[[], None] = lambda: time.sleep(READY_POLL_S)) -> None:
        """Until the log holds the line ``ready`` (or ``ready(log text)`` holds), at most
        ``timeout`` s, calling ``tick()`` between polls (default: sleep 50 ms).

        Raises ProcessError, naming ``what`` is awaited (default: the ready line), when the
        child ends first or ``timeout`` passes."""
        done = ready if callable(ready) else lambda text: ready in text
        what = what or ('its ready line' if callable(ready) else repr(ready))
        deadline = time.monotonic() + timeout
        while not done(self.text()):
            if not self.running():
                raise ProcessError(f'{self.name} exited with status {self.process.returncode} '
                                   f'before {what} (log: {self.log})')
            if time.monotonic() > deadline:
                raise ProcessError(f'{self.name}: no {what} within {timeout:g} s '
                                   f'(log: {self.log})')
            tick()

    def stop(self, waits: Sequence[float] = STOP_WAITS_S, group: bool = False,
             report: Callable[[str], None] = _report,
             first: signal.Signals = signal.SIGINT) -> int:
        """Stop the child (:func:`stop`; ``group``: every signal to its whole process group),
        then SIGKILL what is left of its group (:func:`stop_group_rest`). Returns its exit
        status (negative: the signal that ended it) and keeps in ``ended_on`` the signal it ended
        on."""
        self.ended_on = (stop({self.name: self.pid}, waits, group, report, first)[self.name]
                         if self.running() else 0)
        status = self.process.wait(waits[-1])   # TimeoutExpired: it outlived SIGKILL (reported)
        stop_group_rest(self.name, self.pid, report)
        return status


def _named_pid(text: str) -> tuple[str, int]:
    name, _, pid = text.rpartition('=')
    if not name or not pid.isdigit():
        raise argparse.ArgumentTypeError(f'{text!r} is not NAME=PID')
    return name, int(pid)


def main(argv: list[str] | None = None) -> int:
    """``python -m emg_ankle_control.processes [--prefix P] [--waits S S S] NAME=PID ... [--then
    NAME=PID ...]``:
    stop each group of processes together (:func:`stop`), one group after the other. Exit
    status 1 if one had to be killed."""
    parser = argparse.ArgumentParser(prog='python -m emg_ankle_control.processes',
                                     description=main.__doc__.splitlines()[0])
    parser.add_argument('processes', nargs='*', type=_named_pid, metavar='NAME=PID')
    parser.add_argument('--then', nargs='+', type=_named_pid, action='append', default=[],
                        metavar='NAME=PID', help='stopped once the ones before have ended')
    parser.add_argument('--prefix', default='', help='of every line reported')
    parser.add_argument('--waits', nargs=3, type=float, default=STOP_WAITS_S,
                        metavar=('SIGINT', 'SIGTERM', 'SIGKILL'),
                        help='s waited after each signal (default %(default)s)')
    args = parser.parse_args(argv)
    killed = False
    for stage in (args.processes, *args.then):
        ended = stop(dict(stage), args.waits, report=lambda line: _report(args.prefix + line))
        killed |= signal.SIGKILL in ended.values()
    return 1 if killed else 0


if __name__ == '__main__':
    sys.exit(main())
