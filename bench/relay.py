"""One process of the bare rclpy relay chain, the baseline of the live-graph benchmark.

    python -m bench.relay STAGE [--rate HZ] [--samples-per-packet N]
                                [--prefix /bench] [--lifetime S]

Four processes, like the graph's acquisition -> activation -> MSK -> driver, pass the graph's own
message types and sizes, with its executor (``vsem_driver.ros.runtime.run_node``, i.e.
``make_executor``) and QoS (``vsem_driver.ros.interface.STREAM_QOS``), and do nothing else:

- ``source``: the acquisition clock. Sample k has the time ``t0 + k / rate``, on the timer's
  nominal schedule; a timer at the packet period publishes every packet whose last sample's time
  has come, as ``EmgSamples``
  (2 channels x N samples) on ``PREFIX/hop0``, stamped with that last sample's time;
- ``activation``: ``EmgSamples`` -> ``MuscleActivation`` (6 arrays of N) on ``PREFIX/hop1``;
- ``msk``: ``MuscleActivation`` -> ``AnkleTorque`` on ``PREFIX/hop2``;
- ``sink``: ``AnkleTorque`` -> ``CommandLatency`` on ``PREFIX/command_latency``: the command's
  stamp and sequence, and seconds from its stamp to its receipt (the driver's
  ``command_latency`` without the CAN write).

Header and sequence pass unchanged. Every process stops by itself after ``--lifetime`` seconds
(and on Ctrl-C / SIGTERM).
"""
from __future__ import annotations

import argparse
import os
import signal
import sys
import threading

import numpy as np
from rclpy.node import Node
from std_msgs.msg import Header

from emg_ankle_control.codec import (activation_arrays, activation_message, emg_message,
                                     emg_samples, packets_due, sample_offset_ns)
from emg_ankle_control.names import EMG_CHANNELS
from emg_ankle_msgs.msg import AnkleTorque, CommandLatency, EmgSamples, MuscleActivation
from vsem_driver.ros.interface import STREAM_QOS
from vsem_driver.ros.stamps import ns_to_stamp, stamp_age_s
from vsem_driver.ros.runtime import run_node

DEFAULT_PREFIX = '/bench'   # the topics of the chain: <prefix>/hop<k>, <prefix>/command_latency
STAGES = ('source', 'activation', 'msk', 'sink')
CHANNELS = list(EMG_CHANNELS)
LATENCY_TOPIC = 'command_latency'


def hop_topic(prefix: str, hop: int) -> str:
    """Topic of the messages leaving hop ``hop`` (0 = the source)."""
    return f'{prefix}/hop{hop}'


class RelayNode(Node):
    """One stage of the bare chain (module docstring)."""

    def __init__(self, stage: str, rate: float, samples_per_packet: int, prefix: str) -> None:
        super().__init__(f'bench_relay_{stage}')
        self.stage = stage
        self.rate = rate
        self.n = samples_per_packet
        index = STAGES.index(stage)
        qos = STREAM_QOS.profile()
        if stage == 'source':
            self.publisher = self.create_publisher(EmgSamples, hop_topic(prefix, 0), qos)
            self.block = np.zeros((len(CHANNELS), self.n))
            self.sequence = 0
            self.t0 = None
            self.timer = self.create_timer(self.n / rate, self.on_tick)
            return
        inputs = {'activation': EmgSamples, 'msk': MuscleActivation, 'sink': AnkleTorque}
        callbacks = {'activation': self.on_emg, 'msk': self.on_activation,
                     'sink': self.on_command}
        if stage == 'sink':
            self.publisher = self.create_publisher(CommandLatency, f'{prefix}/{LATENCY_TOPIC}',
                                                   qos)
        else:
            output = MuscleActivation if stage == 'activation' else AnkleTorque
            self.publisher = self.create_publisher(output, hop_topic(prefix, index), qos)
        self.create_subscription(inputs[stage], hop_topic(prefix, index - 1), callbacks[stage],
                                 qos)

    def on_tick(self) -> None:
        now = self.get_clock().now().nanoseconds
        if self.t0 is None:
            # on the timer's nominal schedule (this tick's due time, not its late start), so a
            # later tick that runs less late than this one still finds its packet due
            nominal = now + self.timer.time_until_next_call() - sample_offset_ns(self.n,
                                                                                 self.rate)
            self.t0 = nominal - sample_offset_ns(self.n - 1, self.rate)
        # packets whose last sample has its time at or before now
        due = packets_due(self.t0, now, self.rate, self.n)
        while self.sequence < due:
            last = (self.sequence + 1) * self.n - 1
            self.publisher.publish(emg_message(
                EmgSamples, Header(stamp=ns_to_stamp(self.t0 + sample_offset_ns(last, self.rate))),
                self.sequence, self.rate, CHANNELS, self.block, False))
            self.sequence += 1

    def on_emg(self, msg: EmgSamples) -> None:
        block = emg_samples(msg)
        self.publisher.publish(activation_message(MuscleActivation, msg.header, msg.sequence,
                                                  msg.sample_rate, block, block, block))

    def on_activation(self, msg: MuscleActivation) -> None:
        activation = activation_arrays(msg)[2]
        self.publisher.publish(AnkleTorque(header=msg.header, sequence=msg.sequence,
                                           torque=float(activation[0, -1])))

    def on_command(self, msg: AnkleTorque) -> None:
        now = self.get_clock().now().nanoseconds
        self.publisher.publish(CommandLatency(header=msg.header, sequence=msg.sequence,
                                              latency=stamp_age_s(msg.header.stamp, now)))


def _stop_after(seconds: float) -> None:
    """Interrupt this process (as Ctrl-C does) after ``seconds``: the chain stops by itself."""
    timer = threading.Timer(seconds, os.kill, (os.getpid(), signal.SIGINT))
    timer.daemon = True
    timer.start()


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog='python -m bench.relay',
                                     description=__doc__.splitlines()[0])
    parser.add_argument('stage', choices=STAGES)
    parser.add_argument('--rate', type=float, default=1000.0, help='samples/s (default 1000)')
    parser.add_argument('--samples-per-packet', type=int, default=1, help='default 1')
    parser.add_argument('--prefix', default=DEFAULT_PREFIX,
                        help=f'topic prefix (default {DEFAULT_PREFIX})')
    parser.add_argument('--lifetime', type=float, default=120.0,
                        help='stop after this many seconds (default 120)')
    args = parser.parse_args(argv)
    if not 1 <= args.samples_per_packet <= 1000:
        parser.error(f'--samples-per-packet = {args.samples_per_packet} is outside [1, 1000]')
    if not 1.0 <= args.rate <= 20000.0:
        parser.error(f'--rate = {args.rate:g} Hz is outside [1, 20000] Hz')
    if not args.lifetime > 0:
        parser.error(f'--lifetime = {args.lifetime:g} s must be > 0')
    _stop_after(args.lifetime)
    return run_node(lambda: RelayNode(args.stage, args.rate, args.samples_per_packet,
                                      args.prefix), args=['--ros-args'])


if __name__ == '__main__':
    sys.exit(main())
