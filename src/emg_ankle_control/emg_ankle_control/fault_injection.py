"""EMG faults injected at the acquisition, for the fault-injection suite and the soak run.

``emg_acquisition_node`` applies them to the packets it sends when started with
``allow_fault_injection: true`` (never on a device in use) and told so on
``/emg_acquisition_node/inject_fault`` (``std_msgs/String``). A command is ``KIND:VALUE``:

| command | effect |
|---|---|
| ``flat:S`` | both channels hold their last value for S seconds (electrode off) |
| ``saturate:S`` | amplifier at its rail: x 100 on a ``saturation`` V step, clipped, for S s |
| ``mains:S`` | 5 mV of mains hum (50 Hz, or ``mains_frequency``) added for S seconds |
| ``nan:N`` | the next N packets carry NaN / inf samples |
| ``drop:N`` | the next N packets are not sent (a sequence gap) |
| ``reorder:N`` | the next N pairs of packets are sent swapped |
| ``clock_jump:S`` | from now on the stamps are S seconds off (once) |
| ``clear`` | every fault off |

``saturate`` adds the offset step so that about half the samples sit on the rail however weak
the EMG is at that moment (x 100 alone leaves a quiet channel below the rail).
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from vsem_driver.ros.stamps import NS_PER_S

KINDS = ('flat', 'saturate', 'mains', 'nan', 'drop', 'reorder', 'clock_jump', 'clear')
MAINS_AMPLITUDE = 5e-3  # V
SATURATION_GAIN = 100.0


class FaultCommandError(ValueError):
    """An inject_fault command that is not ``KIND:VALUE`` with a known kind and a number."""


@dataclass
class Packet:
    """One packet on its way out: sequence number, first-sample stamp (ns), samples (channels, n)."""

    sequence: int
    stamp: int
    block: np.ndarray


@dataclass
class EmgFaultInjector:
    """Applies the active faults to the packets, in order (see module docstring)."""

    sample_rate: float
    saturation: float = 0.01
    mains_frequency: float = 50.0
    _until: dict = field(default_factory=dict)     # kind -> stamp (ns) where it ends
    _packets: dict = field(default_factory=dict)   # kind -> packets left
    _clock_offset: int = 0
    _held: Packet | None = None
    _flat_value: np.ndarray | None = None

    def command(self, text: str, now: int) -> str:
        """Start the fault ``text`` at time ``now`` (ns); returns what was started."""
        kind, _, value = text.strip().partition(':')
        if kind not in KINDS:
            raise FaultCommandError(f'inject_fault {text!r}: kind must be one of {KINDS}')
        if kind == 'clear':
            self._until.clear()
            self._packets.clear()
            self._clock_offset = 0
            return 'cleared'
        try:
            amount = float(value)
        except ValueError:
            raise FaultCommandError(f'inject_fault {text!r}: {value!r} is not a number') from None
        if kind == 'clock_jump':
            self._clock_offset += round(amount * NS_PER_S)
        elif kind in ('nan', 'drop', 'reorder'):
            if not 0 < amount <= 100000:
                raise FaultCommandError(f'inject_fault {text!r}: N must be in (0, 100000]')
            self._packets[kind] = int(amount)
        else:
            if not 0 < amount <= 3600:
                raise FaultCommandError(f'inject_fault {text!r}: seconds must be in (0, 3600]')
            self._until[kind] = now + round(amount * NS_PER_S)
        return f'{kind}:{value}'

    def _active(self, kind: str, stamp: int) -> bool:
        return self._until.get(kind, -1) > stamp

    def _take(self, kind: str) -> bool:
        if self._packets.get(kind, 0) > 0:
            self._packets[kind] -= 1
            return True
        return False

    def apply(self, packet: Packet) -> list[Packet]:
        """The packets to send instead of ``packet`` (none, it, or a held one and it)."""
        stamp, block = packet.stamp + self._clock_offset, packet.block.copy()
        if self._active('flat', packet.stamp):
            if self._flat_value is None:
                self._flat_value = block[:, :1].copy()
            block[:] = self._flat_value
        else:
            self._flat_value = None
        if self._active('saturate', packet.stamp):
            block = np.clip(block * SATURATION_GAIN + self.saturation,
                            -self.saturation, self.saturation)
        if self._active('mains', packet.stamp):
            t = packet.stamp / NS_PER_S + np.arange(block.shape[1]) / self.sample_rate
            block = block + MAINS_AMPLITUDE * np.sin(2 * np.pi * self.mains_frequency * t)
        if self._take('nan'):
            block[0, 0], block[-1, -1] = np.nan, np.inf
        out = Packet(packet.sequence, stamp, block)
        if self._take('drop'):
            return []
        if self._held is not None:
            held, self._held = self._held, None
            return [out, held]
        if self._take('reorder'):
            self._held = out
            return []
        return [out]
