"""Benchmark of the driver path (not a test): latency through vsem_driver_node, CPU per process.

Starts the loopback bus server, the simulated VSeM and the driver (as the tests do), streams a
0.5 Hz torque sinusoid on /ankle/torque_command at ``--rate`` Hz (1 kHz = the MSK node with one
EMG sample per packet) and records, from this process:

- command -> torque frame: publish time to the arrival of its torque frame at a third bus client;
- state frame -> /prosthesis/state: arrival of a device state frame at the third client to the
  arrival of the ProsthesisState carrying the same angle and velocity;
- CPU use of each process (psutil), commands published vs torque frames seen.

    source scripts/env.sh && python test/bench/bench_driver.py --seconds 10 --rate 1000
"""
from __future__ import annotations

import argparse
import math
import sys
import tempfile
from pathlib import Path

import numpy as np
import psutil

HERE = Path(__file__).resolve().parent
sys.path[:0] = [str(HERE.parent), str(HERE)]

from vsem_harness import Vsem  # noqa: E402
from rosgraph import RosGraph, next_domain_id  # noqa: E402

from vsem_driver import protocol as proto  # noqa: E402


def _percentiles(name: str, values_s) -> str:
    ms = 1e3 * np.asarray(values_s)
    return (f'{name}: n={len(ms)}, p50 {np.percentile(ms, 50):.2f} ms, '
            f'p99 {np.percentile(ms, 99):.2f} ms, max {ms.max():.2f} ms')


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--seconds', type=float, default=10.0)
    parser.add_argument('--rate', type=float, default=1000.0, help='command rate, Hz')
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as log_dir:
        graph = RosGraph(domain_id=next_domain_id(), log_dir=Path(log_dir))
        try:
            vsem = Vsem(graph)
            vsem.wait_ready()
            processes = {name: psutil.Process(p.pid) for name, p in graph.processes.items()}
            for process in processes.values():
                process.cpu_percent()
            start = vsem.stream(lambda t: 8.0 * math.sin(math.pi * t), rate=args.rate)
            vsem.spin(args.seconds)
            vsem.stop_stream()
            cpu = {name: process.cpu_percent() for name, process in processes.items()}
            vsem.spin(0.05)
            enable = min(t for t, f in vsem.recorder.of(proto.EnableCommand, start) if f.enable)
            frames = [(t, f) for t, f in vsem.torque_frames(enable)]
            # pair each torque frame with the latest command of the same value before it
            published = [(t, v) for t, v in vsem.published if t >= start]
            command_latency = []
            index = 0
            for t_frame, frame in frames:
                while index + 1 < len(published) and published[index + 1][0] <= t_frame:
                    index += 1
                for t_pub, value in reversed(published[max(0, index - 50):index + 1]):
                    if abs(value - frame.torque) <= proto.Protocol().scales.torque / 2:
                        command_latency.append(t_frame - t_pub)
                        break
            state_frames = {(round(f.angle, 6), round(f.velocity, 4)): t
                            for t, f in vsem.recorder.of(proto.DeviceState, enable)}
            state_latency = [t - state_frames[key] for t, s in vsem.states if t >= enable
                             and s.ankle_velocity != 0.0
                             and (key := (round(s.ankle_angle, 6), round(s.ankle_velocity, 4)))
                             in state_frames]
            print(f'driver path, commands at {args.rate:g} Hz for {args.seconds:g} s')
            after_enable = sum(1 for t, _ in vsem.published if t >= enable)
            print(f'commands published after the enable frame {after_enable}, '
                  f'torque frames {len(frames)}')
            print(_percentiles('command -> torque frame', command_latency))
            print(_percentiles('state frame -> /prosthesis/state', state_latency))
            faults = {s.fault_text for _, s in vsem.states if s.driver_fault_bits}
            print(f'driver faults during the run: {sorted(faults) or "none"}')
            print('CPU %: ' + ', '.join(f'{name} {value:.0f}' for name, value in cpu.items())
                  + ' (test process: recorder + publisher)')
            vsem.close()
        finally:
            graph.close()
    return 0


if __name__ == '__main__':
    sys.exit(main())
