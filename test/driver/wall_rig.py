"""The simulated prosthesis in a closed loop with the driver's safety supervisor, without
processes: the pure rig of the envelope tests (docs/safety.md, "The soft range of motion") and
of the MSK model in the loop (docs/closed_loop.md, "The muscles' damping in the loop").

The device (``vsem_driver.sim.mechanics.SimulatedVsem``) steps at its integration step; its state
frames (500 Hz) reach the supervisor, and the supervisor's torque frames reach the device, each
``round_trip / 2`` plus a uniform random ``jitter`` later; commands come at 100 Hz, as from the
MSK node with 10-sample EMG packets, computed from the newest state frame the driver received.
"""
from __future__ import annotations

import heapq
import random
import math
from typing import Callable, NamedTuple

from emg_ankle_control.model.msk import MuscleModel, VelocityLowPass
from emg_ankle_control.model.parameters import MskParameters
from vsem_driver.device.safety.limits import SafetyLimits
from vsem_driver.device.safety.supervisor import SafetySupervisor
from vsem_driver.sim.mechanics import HumanCoupling, IntactJoint, SimParameters, SimulatedVsem

STATE_PERIOD_STEPS = 4      # 500 Hz at the 0.5 ms step
COMMAND_PERIOD_STEPS = 20   # 100 Hz

# command(t, angle, velocity): torque (N*m) from the time and the newest state frame received
Command = Callable[[float, float, float], float]


class Approach(NamedTuple):
    """How near the ankle came to each hard limit, and what latched."""
    highest: float        # rad, the largest angle reached
    lowest: float         # rad, the smallest angle reached
    faults: int           # the supervisor's latched faults at the end
    final_angle: float    # rad
    final_swing: float    # rad, max - min of the angle over the last 0.5 s
    sent: list            # (t, torque reference the device holds), every step

    def margin(self, limits: SafetyLimits, sign: float) -> float:
        """Distance (rad) left to the hard limit toward ``sign`` (+1: dorsiflexion)."""
        if sign > 0:
            return limits.max_ankle_angle - self.highest
        return self.lowest - limits.min_ankle_angle


def step_command(torque: float, at: float = 0.2) -> Command:
    return lambda t, angle, velocity: torque if t >= at else 0.0


def ramp_command(torque: float, seconds: float = 1.0) -> Command:
    return lambda t, angle, velocity: torque * min(t / seconds, 1.0)


def model_command(params: MskParameters, dorsiflexor: float, plantarflexor: float,
                  velocity_cutoff: float, rise: float = 1.0) -> Command:
    """The MSK node's command: eqs. 3-12 on the measured angle and on the velocity low-passed
    at ``velocity_cutoff`` (Hz, 0: unfiltered), as ``msk_node`` runs, with the activations
    rising linearly over ``rise`` s and constant after."""
    model, velocity_filter = MuscleModel(params), VelocityLowPass(velocity_cutoff)

    def command(t: float, angle: float, velocity: float) -> float:
        seen = velocity_filter.process(t, velocity)[0]
        share = min(t / rise, 1.0)
        return float(model.evaluate(share * dorsiflexor, share * plantarflexor, angle,
                                    seen).torque)
    return command


def run(command: Command, seconds: float, limits: SafetyLimits = SafetyLimits(),
        round_trip: float = 0.002, jitter: float = 0.0, coupling: HumanCoupling | None = None,
        seed: int = 0,
        intact: Callable[[float], IntactJoint] = lambda t: IntactJoint(0.0, 0.0, 0.0)
        ) -> Approach:
    """Drive the simulated foot with ``command(t, angle, velocity)`` (N*m) through the
    supervisor for ``seconds``.

    ``coupling``: the person on the prosthesis, following the intact ankle ``intact(t)``
    (standing still at 0 rad by default), the prosthesis starting at the intact angle; None: the
    free foot.
    """
    rng = random.Random(seed)
    worn = coupling is not None
    start = intact(0.0).angle if worn else 0.0
    supervisor = SafetySupervisor(limits, 0.0)
    supervisor.on_device_heartbeat(0.0)
    supervisor.on_device_state(0.0, start, 0.0)
    supervisor.on_device_status(0.0, True, 0)
    granted, reason = supervisor.request_enable(0.0)
    assert granted, reason
    sim = SimulatedVsem(SimParameters(), angle=start)
    step = sim.parameters.step
    received = (start, 0.0)   # the newest state frame the driver has, (angle, velocity)
    coupling = coupling or HumanCoupling()
    to_driver: list[tuple[float, int, float, float]] = []
    to_device: list[tuple[float, int, float, bool]] = []
    order = 0
    reference, enabled = 0.0, False
    highest = lowest = start
    tail: list[float] = []
    sent: list[tuple[float, float]] = []

    def delayed(t: float) -> float:
        return t + round_trip / 2 + rng.random() * jitter

    for k in range(1, int(seconds / step)):
        t = k * step
        sim.step(reference, enabled, coupling=coupling, intact=intact(t) if worn else None)
        order += 1
        if k % STATE_PERIOD_STEPS == 0:
            measured = sim.measure()
            heapq.heappush(to_driver, (delayed(t), order, measured.angle, measured.velocity))
        while to_driver and to_driver[0][0] <= t:
            _, _, angle, velocity = heapq.heappop(to_driver)
            received = (angle, velocity)
            supervisor.on_device_heartbeat(t)
            output = supervisor.on_device_state(t, angle, velocity)
            if output.torque_frame or not output.enable:
                heapq.heappush(to_device, (delayed(t), order, output.torque_to_send,
                                           output.enable))
        if k % COMMAND_PERIOD_STEPS == 0:
            output = supervisor.on_command(t, command(t, *received), age=0.005)
            heapq.heappush(to_device, (delayed(t), order, output.torque_to_send, output.enable))
        while to_device and to_device[0][0] <= t:
            _, _, reference, enabled = heapq.heappop(to_device)
        highest, lowest = max(highest, sim.angle), min(lowest, sim.angle)
        sent.append((t, reference if enabled else 0.0))
        if t > seconds - 0.5:
            tail.append(sim.angle)
    return Approach(highest, lowest, supervisor.faults, sim.angle, max(tail) - min(tail), sent)


def worst_case_table(round_trips=(0.002, 0.006, 0.012, 0.020), jitter: float = 0.003) -> str:
    """docs/safety.md's table: the distance left to the hard limit (rad) for ``max_torque``
    toward each end, a step or a 1 s ramp, held 10 s, free foot and worn, at each round trip."""
    from vsem_driver.ros.interface import FAULT_RANGE_OF_MOTION
    limits = SafetyLimits()
    person = HumanCoupling(stiffness=300.0, damping=5.0, load_scale=1.0)
    header = ' | '.join(f'{1e3 * rt:g} ms' for rt in round_trips)
    rows = [f'| case | {header} |', '|---|' + '---|' * len(round_trips)]
    for shape, make in (('step', step_command), ('1 s ramp', ramp_command)):
        for sign, end in ((1.0, 'dorsiflexion'), (-1.0, 'plantarflexion')):
            for worn in (False, True):
                cells = []
                for rt in round_trips:
                    approach = run(make(sign * limits.max_torque), 10.0, limits, rt, jitter,
                                   person if worn else None)
                    cells.append('hard limit' if approach.faults & FAULT_RANGE_OF_MOTION
                                 else f'{approach.margin(limits, sign):.3f}')
                who = 'worn' if worn else 'free foot'
                rows.append(f'| {shape} toward {end}, {who} | {" | ".join(cells)} |')
    return '\n'.join(rows)


def rest_sweep(round_trips=(0.002, 0.006, 0.012), seeds=range(4), jitter: float = 0.003) -> str:
    """docs/safety.md's count: the runs of :func:`worst_case_table`'s cases, with several jitter
    seeds, whose ankle does not come to rest (a swing over 0.01 rad in the last 0.5 s) or that
    latch the hard limit."""
    limits = SafetyLimits()
    person = HumanCoupling(stiffness=300.0, damping=5.0, load_scale=1.0)
    lines, runs, worst = [], 0, float('inf')
    for shape, make in (('step', step_command), ('1 s ramp', ramp_command)):
        for sign, end in ((1.0, 'dorsiflexion'), (-1.0, 'plantarflexion')):
            for worn in (False, True):
                for rt in round_trips:
                    for seed in seeds:
                        runs += 1
                        approach = run(make(sign * limits.max_torque), 10.0, limits, rt, jitter,
                                       person if worn else None, seed)
                        margin = approach.margin(limits, sign)
                        worst = min(worst, margin)
                        if approach.faults or approach.final_swing > 0.01:
                            lines.append(f'{shape} toward {end}, '
                                         f'{"worn" if worn else "free foot"}, '
                                         f'{1e3 * rt:g} ms, seed {seed}: faults {approach.faults}, '
                                         f'swing {approach.final_swing:.3f} rad, '
                                         f'{margin:.3f} rad left')
    lines.append(f'{runs} runs, {len(lines)} not at rest or latched; least distance left to the '
                 f'hard limit {worst:.3f} rad')
    return '\n'.join(lines)


def model_at_rest(params: MskParameters, plantarflexor: float, velocity_cutoff: float,
                  angle: float = math.radians(-20.0), dorsiflexor: float = 0.09,
                  round_trip: float = 0.006, jitter: float = 0.003, seconds: float = 3.0,
                  seed: int = 0, rise: float = 1.0) -> Approach:
    """The MSK model in the loop, worn by the simulated person (``config/sim/person.yaml``) who
    stands still at ``angle`` (on the toes by default). Over ``rise`` s the activations grow to
    theirs and the person's load with them, the load always the model's torque at rest at
    ``angle``: if the loop is stable, the ankle stays at rest at ``angle``. TA 0.09: the II.B
    pipeline's noise floor on the consistent subject (docs/closed_loop.md)."""
    model = MuscleModel(params)

    def intact(t: float) -> IntactJoint:
        share = min(t / rise, 1.0)
        load = model.evaluate(share * dorsiflexor, share * plantarflexor, angle, 0.0).torque
        return IntactJoint(angle, 0.0, float(load))
    return run(model_command(params, dorsiflexor, plantarflexor, velocity_cutoff, rise), seconds,
               SafetyLimits(), round_trip, jitter,
               HumanCoupling(stiffness=300.0, damping=5.0, load_scale=1.0), seed, intact=intact)


def damping_table(params: MskParameters, cutoffs=(0.0, 1.0, 2.0),
                  round_trips=(0.006, 0.012, 0.020),
                  activations=(0.2, 0.4, 0.6, 0.8)) -> str:
    """docs/closed_loop.md's table: the swing of the worn ankle (deg, max - min over the last
    0.5 s of 3 s) with the model in the loop, by velocity cutoff, round trip and GAS
    activation."""
    header = ' | '.join(f'GAS {a:g}' for a in activations)
    rows = [f'| velocity_cutoff | round trip | {header} |',
            '|---|---|' + '---|' * len(activations)]
    for cutoff in cutoffs:
        for round_trip in round_trips:
            cells = []
            for activation in activations:
                approach = model_at_rest(params, activation, cutoff, round_trip=round_trip)
                cells.append(f'{math.degrees(approach.final_swing):.2f}'
                             + (f' (faults {approach.faults})' if approach.faults else ''))
            rows.append(f'| {cutoff:g} Hz | {1e3 * round_trip:g} ms | {" | ".join(cells)} |')
    return '\n'.join(rows)


if __name__ == '__main__':
    import sys
    if sys.argv[1:2] == ['--damping']:   # --damping PARAMS.yaml
        from emg_ankle_control.model.parameters import load_yaml
        print(damping_table(load_yaml(sys.argv[2])))
    else:
        print(rest_sweep() if '--sweep' in sys.argv[1:] else worst_case_table())
