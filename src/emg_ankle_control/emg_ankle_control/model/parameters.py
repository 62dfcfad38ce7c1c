"""The parameters of the EMG-driven musculoskeletal model: one schema, one validated dataclass.

``SCHEMA`` lists every parameter once (dotted name, default, range, unit, description). The nodes
declare their ROS parameters from it, the offline tools read the same ROS 2 parameter YAML file
(``config/msk_params.yaml``) through :func:`load_yaml`, and :class:`MskParameters` refuses any
value outside its range with a one-line :class:`ParameterError`. Defaults are the paper's
(Shah et al., Table I and section II); docs/model.md gives the sources of the others.
"""
from __future__ import annotations

import dataclasses
import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping, NamedTuple

import numpy as np
import yaml

from .conventions import radians_from_degrees

MUSCLES = ('dorsiflexor', 'plantarflexor')
GEOMETRIES = ('paper', 'consistent')
# What emg.mvc_* are: maximal voluntary contractions (II.B), or the peak of the trial itself
# (calibrate --mvc-from-trial, for trials without an MVC recording: not MVC-normalised).
NORMALISATIONS = ('mvc', 'trial_peak')
# The MVC values of the two EMG channels (II.B), in channel order: dorsiflexor, plantarflexor.
MVC_PARAMETERS = ('emg.mvc_dorsiflexor', 'emg.mvc_plantarflexor')
# What the MVC values were measured from ('' = not measured): the device path refuses ''.
MVC_SOURCE_PARAMETER = 'emg.mvc_source'
# The section of the YAML file every node and tool reads (node-specific settings go under the
# node's own name, which load_yaml ignores).
YAML_SECTION = '/**'


# Highest signal rate the model accepts, Hz: 100x the usual 1 kHz EMG rate. Filter lengths and
# delay lines grow with the rate (a 1 s envelope window at 1e5 Hz is 1e5 taps).
MAX_SAMPLE_RATE = 100_000.0


class ParameterError(ValueError):
    """A parameter value outside its range, of the wrong type, or unknown (one-line message)."""


def _radians(degrees: float) -> float:
    """A default given in degrees (Table I), in rad (:mod:`.conventions`)."""
    return float(radians_from_degrees(degrees))


def check_sample_rate(sample_rate: float) -> float:
    """``sample_rate`` (Hz) as a float, or ParameterError unless 0 < sample_rate <= 1e5 Hz."""
    if not 0.0 < sample_rate <= MAX_SAMPLE_RATE:
        raise ParameterError(f'sample_rate = {sample_rate:g} Hz is outside (0, '
                             f'{MAX_SAMPLE_RATE:g}] Hz')
    return float(sample_rate)


class ParameterSpec(NamedTuple):
    """One model parameter.

    Attributes
    ----------
    name : str
        Dotted name, as a ROS parameter (``dorsiflexor.max_isometric_force``).
    default : float, int or str
        Default value; its type is the parameter's type.
    minimum, maximum : float or None
        Allowed range (closed, or open when ``exclusive``); None for a choice parameter.
    unit : str
        SI unit ('' when dimensionless).
    description : str
        What it is, with the paper's symbol and equation.
    exclusive : bool
        True when both bounds are excluded (the shape factor: -3 < A < 0).
    choices : tuple of str
        Allowed values of a string parameter.
    """

    name: str
    default: float | int | str
    minimum: float | None
    maximum: float | None
    unit: str
    description: str
    exclusive: bool = False
    choices: tuple[str, ...] = ()

    def range_text(self) -> str:
        """The allowed range as a message shows it: ``[500, 4000] N`` or ``(-3, 0)``."""
        if isinstance(self.default, str) and not self.choices:
            return 'a text'
        if self.choices:
            return 'one of ' + ', '.join(self.choices)
        left, right = ('(', ')') if self.exclusive else ('[', ']')
        unit = f' {self.unit}' if self.unit else ''
        return f'{left}{self.minimum:g}, {self.maximum:g}{right}{unit}'

    def coerce(self, value: Any) -> float | int | str:
        """Return ``value`` as this parameter's type, or raise ParameterError naming it."""
        if isinstance(self.default, str) and not self.choices:
            if not isinstance(value, str):
                raise ParameterError(f'{self.name} = {value!r} is not a text')
            return value
        if self.choices:
            if not isinstance(value, str) or value not in self.choices:
                raise ParameterError(f'{self.name} = {value!r} is not {self.range_text()}')
            return value
        if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
            raise ParameterError(f'{self.name} = {value!r} is not a number')
        unit = f' {self.unit}' if self.unit else ''
        try:
            as_float = float(value)
        except OverflowError:  # an int beyond float range, e.g. 10**400
            raise ParameterError(f'{self.name} = an integer of {len(str(abs(value)))} digits is '
                                 f'outside {self.range_text()}') from None
        if isinstance(self.default, int):
            if as_float != int(value):
                raise ParameterError(f'{self.name} = {value!r} is not an integer')
            number: float | int = int(value)
        else:
            number = as_float
        inside = (self.minimum < number < self.maximum if self.exclusive
                  else self.minimum <= number <= self.maximum)
        if not math.isfinite(number) or not inside:
            raise ParameterError(f'{self.name} = {number:g}{unit} is outside {self.range_text()}')
        return number


def _muscle_specs(muscle: str, max_force: float, force_range: tuple[float, float],
                  optimal_length: float, length_range: tuple[float, float],
                  moment_arm: float, pennation: float, slack: float,
                  pennation_source: str) -> tuple[ParameterSpec, ...]:
    anatomy = {'dorsiflexor': 'tibialis anterior', 'plantarflexor': 'medial gastrocnemius'}[muscle]
    return (
        ParameterSpec(f'{muscle}.max_isometric_force', max_force, *force_range, 'N',
                      f'F_max of the {muscle} (eq. 8), Table I'),
        ParameterSpec(f'{muscle}.optimal_fibre_length', optimal_length, *length_range, 'm',
                      f'l_o of the {muscle} (eqs. 4, 6, 9, 11), Table I'),
        ParameterSpec(f'{muscle}.max_moment_arm', moment_arm, 0.01, 0.065, 'm',
                      f'r_max of the {muscle} (eq. 3), Table I'),
        ParameterSpec(f'{muscle}.pennation_at_optimal', pennation, 0.0, _radians(30.0), 'rad',
                      f'phi_ref of the {muscle} (eqs. 4, 6); {anatomy}, {pennation_source}'),
        ParameterSpec(f'{muscle}.tendon_slack_length', slack, 0.0, 0.6, 'm',
                      f'l_slack of the {muscle} (eq. 4, rigid tendon); {anatomy}, Delp 1990'),
        ParameterSpec(f'{muscle}.shape_factor', -1.0, -3.0, 0.0, '',
                      f'A of the {muscle}, non-linear shape factor (eq. 2), -3 < A < 0',
                      exclusive=True),
        ParameterSpec(f'{muscle}.delay', 0.04, 0.0, 0.2, 's',
                      f'electromechanical delay d of the {muscle} (eq. 1)'),
    )


SCHEMA: tuple[ParameterSpec, ...] = (
    ParameterSpec('emg.highpass_cutoff', 40.0, 5.0, 200.0, 'Hz',
                  'cut-off of the Butterworth high-pass of the raw EMG (II.B)'),
    ParameterSpec('emg.highpass_order', 4, 1, 8, '',
                  'order of the Butterworth high-pass (II.B)'),
    ParameterSpec('emg.envelope_window', 0.1, 0.005, 1.0, 's',
                  'length of the causal moving average of the rectified EMG (II.B)'),
    ParameterSpec(MVC_PARAMETERS[0], 1.0, 1e-9, 100.0, 'V',
                  'MVC envelope value of the tibialis anterior channel (1 for envelopes)'),
    ParameterSpec(MVC_PARAMETERS[1], 1.0, 1e-9, 100.0, 'V',
                  'MVC envelope value of the medial gastrocnemius channel (1 for envelopes)'),
    ParameterSpec('emg.normalisation', 'mvc', None, None, '',
                  'what emg.mvc_* are: mvc (maximal contractions, II.B) or trial_peak (the '
                  "trial's own peak: envelopes not MVC-normalised)", choices=NORMALISATIONS),
    ParameterSpec(MVC_SOURCE_PARAMETER, '', None, None, '',
                  'what emg.mvc_* were measured from, written by calibrate and the activation '
                  "node's calibrate_mvc ('' = not measured: defaults or written by hand; the "
                  'device refuses it)'),
    ParameterSpec('activation.alpha', 0.9486, 0.0, 2.0, '', 'alpha of eq. 1'),
    ParameterSpec('activation.beta1', -0.056, -2.0, 2.0, '', 'beta_1 of eq. 1'),
    ParameterSpec('activation.beta2', 0.000627, -1.0, 1.0, '', 'beta_2 of eq. 1'),
    ParameterSpec('geometry', 'paper', None, None, '',
                  'eq. 4 as printed (paper) or with the dorsiflexor lengthening in '
                  'plantarflexion (consistent); docs/model.md', choices=GEOMETRIES),
    ParameterSpec('theta_ref', _radians(70.0), 1.2217, 2.2690, 'rad',
                  'theta_ref of the plantarflexor = theta_max of the dorsiflexor (eq. 4), '
                  'model angle, Table I (70-130 deg)'),
    ParameterSpec('theta_max', _radians(112.0), 1.2217, 2.2690, 'rad',
                  'theta_max of the plantarflexor = theta_ref of the dorsiflexor (eqs. 3-4), '
                  'model angle, Table I (70-130 deg)'),
    *_muscle_specs('dorsiflexor', 1800.0, (500.0, 4000.0), 0.065, (0.02, 0.145), 0.0449,
                   _radians(5.0), 0.223, 'Delp 1990'),
    *_muscle_specs('plantarflexor', 4800.0, (500.0, 6000.0), 0.0402, (0.02, 0.06), 0.0375,
                   _radians(17.0), 0.408, 'Delp 1990'),
    ParameterSpec('contraction.width', 0.56, 0.1, 2.0, '', 'w of the force-length curve (eq. 9)'),
    ParameterSpec('contraction.max_velocity', 10.0, 1.0, 30.0, 'l_o/s',
                  'v_max of eq. 10 in optimal fibre lengths per second'),
    ParameterSpec('contraction.shape_k', 5.0, 0.1, 20.0, '',
                  'K of the force-velocity curve (eq. 10)'),
    ParameterSpec('contraction.force_n', 1.5, 1.0, 3.0, '',
                  'N, eccentric force enhancement of eq. 10'),
    ParameterSpec('contraction.passive_strain', 0.56, 0.1, 2.0, '',
                  'eps_pe, reference strain of the parallel element (eq. 11)'),
)

SPECS: dict[str, ParameterSpec] = {spec.name: spec for spec in SCHEMA}

# What the fitter optimises (eq. 13, section II.E): the paper's F_max, l_o, r_max of each muscle
# and the shared theta_ref / theta_max, plus each muscle's own delay d and shape factor A.
FIT_PARAMETERS: tuple[str, ...] = (
    *(f'{m}.{f}' for m in MUSCLES for f in ('max_isometric_force', 'optimal_fibre_length',
                                           'max_moment_arm')),
    'theta_ref', 'theta_max',
    *(f'{m}.{f}' for m in MUSCLES for f in ('delay', 'shape_factor')),
)


@dataclass(frozen=True)
class EmgParameters:
    """EMG processing (II.B): high-pass, envelope and MVC normalisation."""

    highpass_cutoff: float
    highpass_order: int
    envelope_window: float
    mvc_dorsiflexor: float
    mvc_plantarflexor: float
    normalisation: str
    mvc_source: str


@dataclass(frozen=True)
class ActivationParameters:
    """Coefficients of the neural activation filter, eq. 1."""

    alpha: float
    beta1: float
    beta2: float


@dataclass(frozen=True)
class MuscleParameters:
    """One virtual muscle (eqs. 1-11)."""

    max_isometric_force: float
    optimal_fibre_length: float
    max_moment_arm: float
    pennation_at_optimal: float
    tendon_slack_length: float
    shape_factor: float
    delay: float


@dataclass(frozen=True)
class ContractionParameters:
    """Shared constants of the Hill-type contraction dynamics, eqs. 9-11."""

    width: float
    max_velocity: float
    shape_k: float
    force_n: float
    passive_strain: float


_SECTIONS: dict[str, type] = {
    'emg': EmgParameters,
    'activation': ActivationParameters,
    'dorsiflexor': MuscleParameters,
    'plantarflexor': MuscleParameters,
    'contraction': ContractionParameters,
}


@dataclass(frozen=True)
class MskParameters:
    """Every parameter of the model, validated against ``SCHEMA`` on construction.

    ``theta_ref`` and ``theta_max`` are the plantarflexor's; the dorsiflexor uses them swapped
    (section II.E): see :meth:`muscle_angles`.
    """

    emg: EmgParameters
    activation: ActivationParameters
    geometry: str
    theta_ref: float
    theta_max: float
    dorsiflexor: MuscleParameters
    plantarflexor: MuscleParameters
    contraction: ContractionParameters

    def __post_init__(self) -> None:
        for spec in SCHEMA:
            spec.coerce(_get(self, spec.name))
        poles = np.abs(np.roots([1.0, self.activation.beta1, self.activation.beta2]))
        if poles.size and poles.max() >= 1.0:
            raise ParameterError(
                f'activation.beta1 = {self.activation.beta1:g}, activation.beta2 = '
                f'{self.activation.beta2:g} make eq. 1 unstable (pole magnitude '
                f'{poles.max():.3g}, must be < 1)')

    @classmethod
    def default(cls) -> MskParameters:
        """The defaults of ``SCHEMA`` (Table I fitted values)."""
        return _build({spec.name: spec.default for spec in SCHEMA})

    def muscle(self, name: str) -> MuscleParameters:
        """The parameters of ``'dorsiflexor'`` or ``'plantarflexor'``."""
        if name not in MUSCLES:
            raise ParameterError(f'muscle = {name!r} is not one of {", ".join(MUSCLES)}')
        return getattr(self, name)

    def muscle_angles(self, name: str) -> tuple[float, float]:
        """``(theta_ref, theta_max)`` of one muscle: swapped for the dorsiflexor (II.E)."""
        self.muscle(name)
        if name == 'plantarflexor':
            return self.theta_ref, self.theta_max
        return self.theta_max, self.theta_ref


def _get(params: MskParameters, name: str) -> Any:
    value: Any = params
    for part in name.split('.'):
        value = getattr(value, part)
    return value


def _build(flat: Mapping[str, Any]) -> MskParameters:
    kwargs: dict[str, Any] = {
        section: cls(**{f.name: flat[f'{section}.{f.name}'] for f in dataclasses.fields(cls)})
        for section, cls in _SECTIONS.items()
    }
    for name in ('geometry', 'theta_ref', 'theta_max'):
        kwargs[name] = flat[name]
    return MskParameters(**kwargs)


def to_flat(params: MskParameters) -> dict[str, float | int | str]:
    """Dotted name -> value of every parameter, in ``SCHEMA`` order."""
    return {spec.name: _get(params, spec.name) for spec in SCHEMA}


def from_flat(values: Mapping[str, Any]) -> MskParameters:
    """Parameters from dotted names; names not given keep their defaults, unknown names refused.

    Raises
    ------
    ParameterError
        For an unknown name, or a value of the wrong type or outside its range.
    """
    unknown = sorted(set(values) - set(SPECS))
    if unknown:
        raise ParameterError(f'unknown parameter {unknown[0]!r} (known: see docs/model.md)')
    flat = {spec.name: spec.default for spec in SCHEMA}
    flat.update({name: SPECS[name].coerce(value) for name, value in values.items()})
    return _build(flat)


def replace(params: MskParameters, **dotted: Any) -> MskParameters:
    """A validated copy with some changed: ``replace(p, **{'dorsiflexor.delay': 0.05})``."""
    return from_flat({**to_flat(params), **dotted})


def with_mvc(params: MskParameters, mvc: tuple[float, float]) -> MskParameters:
    """A validated copy with the MVC values ``mvc = (dorsiflexor, plantarflexor)`` (II.B)."""
    return replace(params, **{name: float(value) for name, value in zip(MVC_PARAMETERS, mvc,
                                                                         strict=True)})


# Parameter names have at most this many dotted parts (dorsiflexor.max_isometric_force).
_MAX_NAME_PARTS = 2


def _flatten(mapping: Mapping[str, Any], prefix: str = '') -> dict[str, Any]:
    flat: dict[str, Any] = {}
    for key, value in mapping.items():
        name = f'{prefix}{key}'
        if isinstance(value, Mapping):
            if name.count('.') + 1 >= _MAX_NAME_PARTS:  # also ends a mapping that holds itself
                raise ParameterError(f'unknown parameter {name!r}: a mapping where a value '
                                     f'belongs (names have at most {_MAX_NAME_PARTS} parts)')
            flat.update(_flatten(value, f'{name}.'))
        else:
            flat[name] = value
    return flat


def load_yaml(path: str | Path) -> MskParameters:
    """Read the ``/**: ros__parameters:`` section of a ROS 2 parameter YAML file.

    Nested mappings and dotted keys are both accepted (``dorsiflexor: {delay: 0.05}`` or
    ``dorsiflexor.delay: 0.05``). Sections of other node names are ignored (node settings).

    Raises
    ------
    ParameterError
        Unreadable file, no ``/**`` section, unknown name, or a value outside its range; the
        message starts with the file name.
    """
    path = Path(path)
    try:
        document = yaml.safe_load(path.read_bytes())  # bytes: yaml checks the encoding
    except OSError as exc:
        raise ParameterError(f'{path}: cannot read: {exc.strerror}') from None
    except yaml.YAMLError as exc:
        problem = str(exc).replace('\n', ' ')
        raise ParameterError(f'{path}: not valid YAML: {problem}') from None
    section = document.get(YAML_SECTION) if isinstance(document, dict) else None
    if not isinstance(section, dict) or not isinstance(section.get('ros__parameters'), dict):
        raise ParameterError(f"{path}: no '{YAML_SECTION}: ros__parameters:' mapping")
    try:
        return from_flat(_flatten(section['ros__parameters']))
    except ParameterError as exc:
        raise ParameterError(f'{path}: {exc}') from None


def _yaml_scalar(spec: ParameterSpec, value: float | int | str) -> str:
    if isinstance(value, float):
        text = repr(value)
        # YAML 1.1 (PyYAML) reads an exponent without a point, repr's '3e-05', as a string
        mantissa, e, exponent = text.partition('e')
        return f'{mantissa}.0e{exponent}' if e and '.' not in mantissa else text
    if isinstance(spec.default, str) and not spec.choices:   # a text: quoted, as YAML reads it
        return json.dumps(value)
    return str(value)


def write_yaml(params: MskParameters, path: str | Path, header_comment: str = '') -> None:
    """Write ``params`` as a ROS 2 parameter file that :func:`load_yaml` reads back exactly.

    Every line carries the unit, range and description of its parameter as a comment;
    ``header_comment`` (may span lines) is written first as ``#`` comments.
    """
    lines = [f'# {line}'.rstrip() for line in header_comment.splitlines()]
    lines += [f'{YAML_SECTION}:', '  ros__parameters:']
    section = None
    for spec in SCHEMA:
        prefix, _, leaf = spec.name.rpartition('.')
        if prefix != section:
            section = prefix
            if prefix:
                lines.append(f'    {prefix}:')
        indent = '      ' if prefix else '    '
        lines.append(f'{indent}{leaf}: {_yaml_scalar(spec, _get(params, spec.name))}'
                     f'  # {spec.range_text()}: {spec.description}')
    Path(path).write_text('\n'.join(lines) + '\n')
