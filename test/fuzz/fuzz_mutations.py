"""Hypothesis strategies that damage a valid file, and the check every reader must pass.

A mutation is applied to the bytes of a valid file: truncation, garbage bytes, a replaced token
(NaN, inf, huge numbers, text, unicode, empty), a deleted, duplicated or split line, a field
added or removed (wrong column count), a renamed header token, or the whole file emptied. Up
to four mutations are stacked, so damage combines.
"""
from __future__ import annotations

import re

from hypothesis import strategies as st

# What may replace one token (a number, a column name, a header value) of a text file.
TOKENS = (
    b'nan', b'NaN', b'inf', b'-inf', b'1e308', b'-1e308', b'1e309', b'1e-320', b'0', b'-0',
    b'', b' ', b'abc', b'1,5', b'0x10', b'1e', b'--1', b'9' * 400, '\u00e4\u00df\u20ac'.encode(),
    '\U0001F9B6'.encode(), b'\xff\xfe', b'\x00', b'\t', b'"', b'time', b'endheader',
    b'inDegrees=yes', b'inDegrees=no', b'tib_ant_r', b'ankle_angle', b'ankle_angle_r',
)
_TOKEN = re.compile(rb'[^\s,]+')


def _replace_token(data: bytes, which: int, token: bytes) -> bytes:
    spans = [m.span() for m in _TOKEN.finditer(data)]
    if not spans:
        return token
    start, end = spans[which % len(spans)]
    return data[:start] + token + data[end:]


def _lines(data: bytes) -> list[bytes]:
    return data.split(b'\n')


def _edit_line(data: bytes, which: int, edit: str, separator: bytes) -> bytes:
    lines = _lines(data)
    index = which % len(lines)
    line = lines[index]
    if edit == 'delete':
        del lines[index]
    elif edit == 'duplicate':
        lines.insert(index, line)
    elif edit == 'split':
        lines[index:index + 1] = [line[:len(line) // 2], line[len(line) // 2:]]
    elif edit == 'add_field':
        lines[index] = line + separator + b'1.0'
    elif edit == 'drop_field':
        lines[index] = line.rsplit(separator, 1)[0]
    elif edit == 'swap_next' and index + 1 < len(lines):
        lines[index], lines[index + 1] = lines[index + 1], line
    return b'\n'.join(lines)


@st.composite
def mutation(draw, separator: bytes):
    """One mutation: a function bytes -> bytes, described for hypothesis' report."""
    kind = draw(st.sampled_from(['truncate', 'garbage', 'token', 'line', 'empty', 'bitflip']))
    if kind == 'truncate':
        fraction = draw(st.floats(0.0, 1.0))
        return lambda data: data[:int(len(data) * fraction)]
    if kind == 'garbage':
        where, junk = draw(st.floats(0.0, 1.0)), draw(st.binary(min_size=1, max_size=40))
        return lambda data: data[:int(len(data) * where)] + junk + data[int(len(data) * where):]
    if kind == 'token':
        which, token = draw(st.integers(0, 10_000)), draw(st.sampled_from(TOKENS))
        return lambda data: _replace_token(data, which, token)
    if kind == 'line':
        which = draw(st.integers(0, 10_000))
        edit = draw(st.sampled_from(['delete', 'duplicate', 'split', 'add_field', 'drop_field',
                                     'swap_next']))
        return lambda data: _edit_line(data, which, edit, separator)
    if kind == 'bitflip':
        where, bit = draw(st.floats(0.0, 1.0)), draw(st.integers(0, 7))

        def flip(data: bytes) -> bytes:
            if not data:
                return data
            index = min(int(len(data) * where), len(data) - 1)
            return data[:index] + bytes([data[index] ^ (1 << bit)]) + data[index + 1:]
        return flip
    return lambda data: b''


def damaged(base: bytes, separator: bytes = b','):
    """Strategy: ``base`` with one to four mutations applied in turn."""
    def apply(mutations):
        data = base
        for mutate in mutations:
            data = mutate(data)
        return data
    return st.lists(mutation(separator), min_size=1, max_size=4).map(apply)


def assert_one_line_naming(error: BaseException, *names: str) -> None:
    """The message is one line and contains one of ``names`` (the file or field it is about)."""
    message = str(error)
    assert message and '\n' not in message, repr(message)
    assert any(name in message for name in names), f'{message!r} names none of {names}'
