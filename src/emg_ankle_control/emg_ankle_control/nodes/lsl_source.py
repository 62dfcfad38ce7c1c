"""A Lab Streaming Layer inlet as an EMG source of ``emg_acquisition_node``.

Most research EMG systems (Delsys, Noraxon, OpenBCI, ...) stream over LSL. The inlet resolves a
stream by name (or by type when no name is given), takes the TA and GAS channels by index, and
cuts what arrives into packets of ``n`` samples. LSL time stamps are mapped to ROS time through
the inlet's clock offset, so the packet stamp is the acquisition time of its first sample.

Discovery scope comes from liblsl's configuration (``LSLAPICFG``, ``config/lsl_api.cfg``):
machine scope by default.
"""
from __future__ import annotations

import numpy as np

from vsem_driver.runtime import NodeConfigurationError


class LslSource:
    def __init__(self, stream_name: str, stream_type: str, channel_indices, resolve_timeout: float):
        import pylsl
        self._pylsl = pylsl
        prop, value = ('name', stream_name) if stream_name else ('type', stream_type)
        streams = pylsl.resolve_byprop(prop, value, timeout=resolve_timeout)
        if not streams:
            raise NodeConfigurationError(
                f'no LSL stream with {prop} = {value!r} found within {resolve_timeout} s '
                f'(LSL discovery scope: see LSLAPICFG)')
        info = streams[0]
        self.channel_indices = [int(i) for i in channel_indices]
        if len(self.channel_indices) != 2 or not all(
                0 <= i < info.channel_count() for i in self.channel_indices):
            raise NodeConfigurationError(
                f'lsl_channel_indices = {list(channel_indices)} must be 2 indices in '
                f'[0, {info.channel_count() - 1}] of stream {info.name()!r}')
        self.sample_rate = float(info.nominal_srate())
        if not self.sample_rate > 0:
            raise NodeConfigurationError(
                f'LSL stream {info.name()!r} has an irregular rate; a fixed rate is needed')
        self.inlet = pylsl.StreamInlet(info, max_buflen=10, recover=True)
        self.inlet.open_stream(timeout=resolve_timeout)
        self._offset = self.inlet.time_correction(timeout=resolve_timeout)
        self._samples = np.empty((2, 0))
        self._first_stamp = None  # LSL time (local clock) of the first buffered sample

    def packets(self, n: int, now_ros: int):
        """Yield ``(first_stamp_ros_ns, block (2, n))`` for every complete packet received so far.

        ``now_ros`` is the ROS time (ns) just read by the caller; the LSL clock is read first
        thing, so the two readings are as close together as possible.
        """
        # LSL local clock -> ROS time: the same instant now in both clocks.
        lsl_to_ros = now_ros * 1e-9 - self._pylsl.local_clock()
        chunk, stamps = self.inlet.pull_chunk(timeout=0.0, max_samples=4096)
        if stamps:
            data = np.asarray(chunk, dtype=float)[:, self.channel_indices].T
            if self._first_stamp is None:
                self._first_stamp = stamps[0] + self._offset
            self._samples = np.hstack([self._samples, data])
        while self._samples.shape[1] >= n:
            block, self._samples = self._samples[:, :n], self._samples[:, n:]
            yield round((self._first_stamp + lsl_to_ros) * 1e9), block
            self._first_stamp += n / self.sample_rate
