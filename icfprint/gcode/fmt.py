"""Number and text formatting for G-code: fixed precision, trailing zeros stripped, vectorised.

``format_fixed(values, decimals)`` turns a float array into an object array of strings such as
``"12.5"``, ``"-0.003"``, ``"7"``: the value is rounded once to an integer number of
10^-decimals units (round half to even on its exact binary value, see ``scale``), then printed from
that integer with table look-ups, so the text is a pure function of the input bits (byte-identical runs) and a million
numbers take a few tens of milliseconds instead of a Python loop of ``f"{x:.3f}".rstrip("0")``.

``sanitize_comment`` makes a user string safe to put after ``;``: a newline or carriage return in a
scene name would otherwise end the comment and smuggle the rest of the string in as a command.
"""
from __future__ import annotations

import math
import unicodedata
from decimal import ROUND_HALF_EVEN, Decimal
from functools import lru_cache

import numpy as np

_INT_TABLE_SIZE = 1000  # integer parts below this come from a table (all bed coordinates in mm)
MAX_DECIMALS = 9  # 1e5 mm at 1e-9 mm units still fits an int64
# Fractions of up to this many digits come from one table (10^4 strings, built in ~3 ms): XY at 4 decimals
# and most of E at 7 (4 + 3) are then single look-ups, which split 3-digit tables made ~3 x slower.
TABLE_DIGITS = 4


@lru_cache(maxsize=None)
def _fraction_table(decimals: int) -> np.ndarray:
    """Object array t[k] = "." + k as `decimals` digits without trailing zeros, t[0] = ""."""
    out = [""]
    for k in range(1, 10 ** decimals):
        out.append("." + f"{k:0{decimals}d}".rstrip("0"))
    return np.array(out, dtype=object)


@lru_cache(maxsize=None)
def _padded_table(digits: int) -> np.ndarray:
    """Object array t[k] = k as exactly `digits` digits ("007")."""
    return np.array([f"{k:0{digits}d}" for k in range(10 ** digits)], dtype=object)


@lru_cache(maxsize=None)
def _stripped_table(digits: int) -> np.ndarray:
    """Object array t[k] = k as `digits` digits, trailing zeros stripped ("070" -> "07"), t[0] = ""."""
    return np.array([""] + [f"{k:0{digits}d}".rstrip("0") for k in range(1, 10 ** digits)], dtype=object)


def _padded(values: np.ndarray, digits: int) -> np.ndarray:
    """``values`` as exactly `digits` digits each, from tables of <= 10^TABLE_DIGITS entries."""
    if digits <= TABLE_DIGITS:
        return _padded_table(digits)[values]
    hi, lo = np.divmod(values, 1000)
    return _padded(hi, digits - 3) + _padded_table(3)[lo]


def _fractions(frac: np.ndarray, decimals: int) -> np.ndarray:
    """Fraction strings of integer fractions 0 <= frac < 10^decimals; tables stay at <= 10^TABLE_DIGITS
    entries (longer fractions: the leading digits recursively, then the last three)."""
    if decimals <= TABLE_DIGITS:
        return _fraction_table(decimals)[frac]
    hi, lo = np.divmod(frac, 1000)
    out = _fractions(hi, decimals - 3)  # right when lo == 0
    tail = lo != 0
    if tail.any():
        out[tail] = "." + _padded(hi[tail], decimals - 3) + _stripped_table(3)[lo[tail]]
    return out


@lru_cache(maxsize=None)
def _integer_table() -> np.ndarray:
    return np.array([str(k) for k in range(_INT_TABLE_SIZE)], dtype=object)


def format_scaled(scaled: np.ndarray, decimals: int) -> np.ndarray:
    """Strings of the integers ``scaled`` read as multiples of 10^-decimals (see ``format_fixed``)."""
    if not 0 <= decimals <= MAX_DECIMALS:
        raise ValueError(f"decimals must be in 0..{MAX_DECIMALS}, got {decimals}")
    scaled = np.asarray(scaled, dtype=np.int64)
    unit = 10 ** decimals
    mag = np.abs(scaled)
    whole, frac = np.divmod(mag, unit)
    small = whole < _INT_TABLE_SIZE
    whole_str = np.empty(scaled.shape, dtype=object)
    whole_str[small] = _integer_table()[whole[small]]
    if not small.all():
        whole_str[~small] = [str(int(w)) for w in whole[~small]]
    text = whole_str + _fractions(frac, decimals) if decimals else whole_str
    negative = scaled < 0  # a value that rounds to zero prints as "0", never "-0"
    if negative.any():
        text[negative] = "-" + text[negative]
    return text


def scale(values: np.ndarray, decimals: int) -> np.ndarray:
    """Round ``values`` to integer multiples of 10^-decimals (int64), half to even on the exact binary
    value; non-finite or out-of-range input raises.

    ``values * 10^decimals`` is itself rounded to a float, which can push a value that lies just off a
    tie (1.5e-7 at 7 decimals is 1.4999999999999999e-7) onto the other side of it. Products within a few
    ulps of a tie are rare; those are redone exactly with ``Decimal``.
    """
    values = np.asarray(values, dtype=float)
    if not np.all(np.isfinite(values)):
        raise ValueError("cannot format non-finite numbers (NaN or infinity) as G-code")
    product = values * 10.0 ** decimals
    if np.any(np.abs(product) >= 2.0 ** 62):
        raise ValueError(f"number too large for {decimals} decimals: {values[np.abs(product) >= 2.0 ** 62][0]!r}")
    scaled = np.rint(product)
    near_tie = np.abs(np.abs(product - np.floor(product)) - 0.5) <= 4.0 * np.spacing(np.abs(product))
    if np.any(near_tie):
        exact = [int(Decimal(float(v)).scaleb(decimals).quantize(Decimal(1), rounding=ROUND_HALF_EVEN))
                 for v in np.asarray(values)[near_tie].ravel()]
        scaled[near_tie] = exact
    return scaled.astype(np.int64)


def format_fixed(values: np.ndarray, decimals: int) -> np.ndarray:
    """Object array of fixed-precision strings with trailing zeros (and a bare '.') stripped."""
    return format_scaled(scale(values, decimals), decimals)


def format_number(value: float, decimals: int = 6) -> str:
    """One number, same rule as ``format_fixed`` (header values, comments)."""
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise ValueError(f"value must be a number, got {value!r}")
    if not math.isfinite(float(value)):
        raise ValueError(f"cannot format non-finite number {value!r}")
    return str(format_fixed(np.array([float(value)]), decimals)[0])


def sanitize_comment(text: str) -> str:
    """Printable ASCII only: control and separator characters and non-ASCII become escapes.

    Newline, carriage return, form feed, vertical tab, NEL and the Unicode line/paragraph separators
    can all end a line in some reader; escaping them (``\\n`` → the two characters ``\\x0a``) keeps the
    information and makes it impossible for a user string to start a new G-code line. ``;``, ``(`` and
    ``)`` are kept: after a ``;`` comment marker nothing on the line is read as a command.
    """
    if not isinstance(text, str):
        text = str(text)
    out = []
    for ch in text:
        code = ord(ch)
        if 0x20 <= code < 0x7F:
            out.append(ch)
        elif ch == "\t":
            out.append(" ")
        elif code < 0x100:
            out.append(f"\\x{code:02x}")
        elif unicodedata.category(ch)[0] in "CZ" and ch != " " or code > 0xFFFF:
            out.append(f"\\U{code:08x}")
        else:
            out.append(f"\\u{code:04x}")
    return "".join(out)


def format_param(value) -> str:
    """A header parameter value: numbers fixed precision (6 decimals, zeros stripped), bools lowercase."""
    if isinstance(value, (bool, np.bool_)):
        return "true" if value else "false"
    if isinstance(value, (int, np.integer)):
        return str(int(value))
    if isinstance(value, (float, np.floating)):
        if not math.isfinite(float(value)):
            raise ValueError(f"header parameter value {value!r} is not finite")
        return format_number(float(value), 6)
    if isinstance(value, (tuple, list)):
        return "[" + ", ".join(format_param(v) for v in value) + "]"
    return sanitize_comment(str(value))
